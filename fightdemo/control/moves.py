"""The move set: the strikes cut from the clips plus the moves a designer adds in ``assets/moves.toml``.

A designer's move names a clip (one of the clip database's, one of an imported clip library's, or a BVH file), the
frames to play and the button that launches it; no network is retrained, since a move is only a control series that
the generator follows. A bad entry (a clip that is not there, frames outside it, an unknown button, kind or limb) is a
:class:`MovesError` naming the file and the line; the loader then leaves the move set as it was.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fightdemo import quat, resources
from fightdemo.control.attacks import LIMBS, Strike, limb_speed, signature_peak
from fightdemo.control.clipdb import ClipDB, append_clip
from fightdemo.skeleton import KEY_JOINTS

DEFAULT_PATH = resources.data_dir("assets") / "moves.toml"
# Buttons a move can be bound to, with the pad's names for them (either spelling is accepted in moves.toml).
BUTTONS = {"punch": "A", "kick": "X", "signature": "B", "advanced_l": "LT", "advanced_r": "RT"}
KINDS = ("punch", "kick", "signature")
KEYS = ("name", "clip", "library", "bvh", "frames", "button", "kind", "limb", "peak")


class MovesError(ValueError):
    """A moves file that cannot be used: ``file:line: reason``."""

    def __init__(self, path: str | Path, line: int | None, reason: str):
        self.path, self.line, self.reason = _shown(path), line, reason
        super().__init__(f"{self.path}{f':{line}' if line else ''}: {reason}")


@dataclass(frozen=True)
class MoveSet:
    """The moves the game plays and the clip database they index (with any clip a designer's move brought in)."""

    clips: ClipDB
    strikes: list[Strike]


def _entry_lines(text: str) -> list[tuple[int, dict[str, int]]]:
    """For each ``[[move]]`` table in order: its header's line and the line of each key in it (1-based)."""
    out: list[tuple[int, dict[str, int]]] = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if line.replace(" ", "") == "[[move]]":
            out.append((n, {}))
        elif out and "=" in line and not line.startswith("["):
            out[-1][1].setdefault(line.split("=", 1)[0].strip().strip('"'), n)
    return out


def _motion_of(entry: dict, base: Path, where: tuple[str, int]):
    """The clip a move names outside the clip database: a BVH file or a clip of an imported library (or None)."""
    from fightdemo.mocap.bvh import BvhError
    from fightdemo.mocap.library import import_file, load_motion, read_index

    path, line = where
    if "bvh" in entry:
        bvh = (base / entry["bvh"]).resolve()
        if not bvh.is_file():
            raise MovesError(path, line, f"bvh file {entry['bvh']!r} not found (paths are relative to {base})")
        try:
            return import_file(bvh)
        except (BvhError, ValueError, OSError) as e:
            raise MovesError(path, line, f"bvh file {entry['bvh']!r} cannot be imported ({e})") from None
    if "library" in entry:
        lib = (base / entry["library"]).resolve()
        try:
            index = read_index(lib)
        except FileNotFoundError:
            raise MovesError(
                path, line, f"library {entry['library']!r} is not a clip library (no index.json)"
            ) from None
        found = [e for e in index if e["name"] == entry.get("clip")]
        if not found:
            raise MovesError(path, line, f"clip {entry.get('clip')!r} is not in the library {entry['library']!r}")
        return load_motion(lib, found[0])
    return None


def _fastest(db: ClipDB, k: int, limbs: list[str], first: int, last: int) -> tuple[str, int]:
    """The limb among ``limbs`` that moves fastest (relative to the root) inside [first, last], and that frame."""
    best = max(limbs, key=lambda limb: float(limb_speed(db, k, limb)[first : last + 1].max()))
    return best, first + int(np.argmax(limb_speed(db, k, best)[first : last + 1]))


def _move(db: ClipDB, entry: dict, path: str, lines: tuple[int, dict[str, int]], base: Path) -> tuple[ClipDB, Strike]:
    head, keys = lines

    def at(key: str) -> int:
        return keys.get(key, head)

    for key in entry:
        if key not in KEYS:
            raise MovesError(path, at(key), f"unknown key {key!r} (a move takes {', '.join(KEYS)})")
    button = entry.get("button")
    if button is None:
        raise MovesError(path, head, f"the move has no button (one of {', '.join(BUTTONS)})")
    aliases = {v.lower(): k for k, v in BUTTONS.items()}
    if not isinstance(button, str) or (button not in BUTTONS and button.lower() not in aliases):
        names = ", ".join(f"{k} ({v})" for k, v in BUTTONS.items())
        raise MovesError(path, at("button"), f"unknown button {button!r} (known: {names})")
    button = button if button in BUTTONS else aliases[button.lower()]
    kind = entry.get("kind", button if button in KINDS else None)
    if kind not in KINDS:
        raise MovesError(
            path, at("kind") if "kind" in entry else head, f"kind {kind!r}: give one of {', '.join(KINDS)}"
        )
    if "clip" not in entry and "bvh" not in entry:
        raise MovesError(path, head, "the move names no clip (clip = NAME, or bvh = FILE)")
    motion = _motion_of(entry, base, (path, at("bvh" if "bvh" in entry else "library")))
    if motion is not None:
        db = append_clip(db, motion, kind)
        k = len(db.clips) - 1
    else:
        found = [i for i, c in enumerate(db.clips) if c["name"] == entry["clip"]]
        if not found:
            raise MovesError(
                path,
                at("clip"),
                f"clip {entry['clip']!r} is not in the clip database (give library = FOLDER for an imported clip "
                "library, or bvh = FILE)",
            )
        k = found[0]
    n = db.clips[k]["frames"]
    frames = entry.get("frames", [0, n - 1])
    if (
        not isinstance(frames, list)
        or len(frames) != 2
        or not all(isinstance(v, int) for v in frames)
        or not 0 <= frames[0] < frames[1] <= n - 1
    ):
        raise MovesError(
            path, at("frames"), f"frames {frames!r} out of range: clip {db.clips[k]['name']!r} has frames 0..{n - 1}"
        )
    first, last = frames
    limb = entry.get("limb")
    choices = {"punch": ["Hand_L", "Hand_R"], "kick": ["Foot_L", "Foot_R"], "signature": list(LIMBS)}[kind]
    if limb is not None and limb not in choices + (["all"] if kind == "signature" else []):
        raise MovesError(path, at("limb"), f"limb {limb!r} for a {kind}: give one of {', '.join(choices)}")
    if kind == "signature":
        limb, peak = limb or "all", signature_peak(db, k, first, last)
    elif limb is None:
        limb, peak = _fastest(db, k, choices, first, last)
    else:
        peak = _fastest(db, k, [limb], first, last)[1]
    if "peak" in entry:
        peak = entry["peak"]
        if not isinstance(peak, int) or not first <= peak <= last:
            raise MovesError(path, at("peak"), f"peak {peak!r} is not inside frames [{first}, {last}]")
    speed = 0.0 if limb == "all" else float(limb_speed(db, k, limb)[peak])
    name = str(entry.get("name", db.clips[k]["name"]))
    return db, Strike(k, first, peak, last, limb, kind, speed, name, button, f"{_shown(path)}:{head}")


def _shown(path: str | Path) -> str:
    """``path`` relative to the working directory when it lies below it (as a designer typed it), else absolute."""
    p = Path(path).resolve()
    return str(p.relative_to(Path.cwd())) if p.is_relative_to(Path.cwd()) else str(p)


def load_moves(path: str | Path, db: ClipDB) -> tuple[ClipDB, list[Strike]]:
    """The designer's moves in ``path`` and the clip database extended with the clips they bring in.

    Raises :class:`MovesError` (file and line) for anything wrong; nothing is half-applied."""
    path = Path(path)
    try:
        text = path.read_text()
        data = tomllib.loads(text)
    except OSError as e:
        raise MovesError(path, None, f"cannot read the file ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise MovesError(path, None, f"not UTF-8 text (byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        found = re.search(r"\(at line (\d+)", str(e))
        reason = str(e).split(" (at line")[0]
        raise MovesError(path, int(found.group(1)) if found else None, f"not valid TOML ({reason})") from None
    except ValueError as e:  # tomllib's int() past 4300 digits
        raise MovesError(path, None, f"not valid TOML ({e})") from None
    return moves_from_dict(data, path, db, text)


def moves_from_dict(data: dict, path: str | Path, db: ClipDB, text: str = "") -> tuple[ClipDB, list[Strike]]:
    """The moves of a parsed moves file (``text``, its source, gives the line numbers of the errors)."""
    path = Path(path)
    for key in data:
        if key != "move":
            raise MovesError(path, None, f"unknown table {key!r} (the file holds [[move]] tables only)")
    entries = data.get("move", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise MovesError(path, None, "'move' must be [[move]] tables")
    lines = _entry_lines(text)
    strikes = []
    for i, entry in enumerate(entries):
        db, strike = _move(db, entry, str(path), lines[i] if i < len(lines) else (0, {}), path.parent)
        strikes.append(strike)
    return db, strikes


def move_rows(db: ClipDB, strikes: list[Strike]) -> list[dict]:
    """One row per move for ``fightdemo moves``: button, kind, limb, source clip, frames, peak frame, reach (a hand's
    horizontal distance from the chest at the peak) or height (a foot's), and the targeted peak: the striking limb's
    position at the peak in the root space of the strike's first frame (x right, y up, z forward), which the
    targeting moves onto the opponent."""
    rows = []
    chest = KEY_JOINTS.index("Chest")
    for s in strikes:
        f = db.frames_of(s.clip)
        inv = quat.inv(f.root.rot[s.start])
        limb = s.limb
        if limb == "all":  # a whole-body move strikes with the hand or foot farthest out at its peak
            flat = (f.pos[s.peak] - f.root.pos[s.peak])[:, [0, 2]]
            limb = max(LIMBS, key=lambda name: float(np.linalg.norm(flat[KEY_JOINTS.index(name)])))
        j = KEY_JOINTS.index(limb)
        peak = quat.rotate(inv, f.pos[s.peak, j] - f.root.pos[s.start])
        chest_at = quat.rotate(inv, f.pos[s.peak, chest] - f.root.pos[s.start])
        row = {
            "button": s.trigger,
            "pad": BUTTONS.get(s.trigger, "?"),
            "kind": s.kind,
            "limb": limb if s.limb != "all" else f"all ({limb})",
            "clip": db.clips[s.clip]["name"],
            "source": db.clips[s.clip]["source"],
            "frames": [s.start, s.end],
            "peak_frame": s.peak,
            "targeted_peak_m": [round(float(v), 3) for v in peak],
            "origin": s.origin,
        }
        if "Hand" in limb:
            row["reach_cm"] = round(100 * float(np.hypot(*(peak - chest_at)[[0, 2]])), 1)
        else:
            row["height_cm"] = round(100 * float(peak[1]), 1)
        rows.append(row)
    return rows


def format_moves(rows: list[dict]) -> str:
    """The move set as a markdown table."""
    out = [
        "| button | kind | limb | clip | frames | peak | reach / height | targeted peak (x, y, z m) | from |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | --- | --- |",
    ]
    for r in rows:
        size = f"reach {r['reach_cm']:.0f} cm" if "reach_cm" in r else f"height {r['height_cm']:.0f} cm"
        p = ", ".join(f"{v:+.2f}" for v in r["targeted_peak_m"])
        first, last = r["frames"]
        out.append(
            f"| {r['pad']} ({r['button']}) | {r['kind']} | {r['limb']} | {r['clip']} | {first}-{last} "
            f"| {r['peak_frame']} | {size} | {p} | {r['origin']} |"
        )
    counts = {k: sum(r["kind"] == k for r in rows) for k in KINDS}
    out.append("")
    out.append(
        f"{len(rows)} moves: {counts['punch']} punches and arm strikes, {counts['kick']} kicks, "
        f"{counts['signature']} signature moves"
    )
    return "\n".join(out)
