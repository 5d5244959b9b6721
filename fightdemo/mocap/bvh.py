"""BVH reading and writing: any channel and rotation order, 3- or 6-channel joints,
End Sites, CRLF or tabs. Errors name the file and the line or frame.

Reading is bounded (see docs/robustness.md): Frame Time within 1/1000..1 s, at most MAX_JOINTS joints, 6 distinct
channels a joint, MAX_FRAMES frames and MAX_VALUES motion values; beyond that a :class:`BvhError` says which.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fightdemo import quat

MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-3, 1.0  # seconds per frame: 1000 fps down to 1 fps
MAX_JOINTS = 512
MAX_FRAMES = 1_000_000  # 9 hours at 30 fps, 2.3 at 120
MAX_VALUES = 100_000_000  # frames x channels: 800 MB as float64
_INT = re.compile(r"[0-9]+")

_POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
_ROT = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}


class BvhError(ValueError):
    """A BVH file that cannot be read; the message names the file and where."""

    def __init__(self, path: str | Path, reason: str, line: int | None = None, frame: int | None = None):
        self.path, self.reason, self.line, self.frame = str(path), reason, line, frame
        where = "".join([f", line {line}" if line is not None else "", f", frame {frame}" if frame is not None else ""])
        super().__init__(f"{path}{where}: {reason}")


@dataclass
class Bvh:
    """A parsed BVH clip. ``motion`` holds the raw channel values, one row per frame."""

    names: list[str]
    parents: list[int]
    offsets: np.ndarray  # (J, 3)
    channels: list[tuple[str, ...]]
    frame_time: float
    motion: np.ndarray  # (T, C) float64
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)
    path: str = ""

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def frames(self) -> int:
        return self.motion.shape[0]

    def channel_columns(self) -> list[slice]:
        cols, start = [], 0
        for ch in self.channels:
            cols.append(slice(start, start + len(ch)))
            start += len(ch)
        return cols

    def local_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations (T, J, 4) and translations (T, J, 3); position channels replace offsets."""
        t, j = self.frames, len(self.names)
        rot = quat.identity((t, j))
        pos = np.broadcast_to(self.offsets, (t, j, 3)).copy()
        for k, (ch, cols) in enumerate(zip(self.channels, self.channel_columns(), strict=True)):
            values = self.motion[:, cols]
            order = "".join(_ROT[c] for c in ch if c in _ROT)
            rot_cols = [i for i, c in enumerate(ch) if c in _ROT]
            if order:
                rot[:, k] = quat.from_euler(values[:, rot_cols], order)
            for i, c in enumerate(ch):
                if c in _POS:
                    pos[:, k, _POS[c]] = values[:, i]
        return rot, pos


def _tokens(text: str):
    for lineno, line in enumerate(text.splitlines(), start=1):
        for tok in line.split():
            yield lineno, tok


def read_bvh(path: str | Path) -> Bvh:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise BvhError(path, f"cannot read file: {e.strerror or e}") from e
    if b"\x00" in raw[:4096]:
        raise BvhError(path, "not a BVH file (binary content)")
    text = raw.decode("utf-8", errors="replace")
    head, sep, body = text.partition("MOTION")
    if not head.lstrip().startswith("HIERARCHY"):
        first = head.strip().split(None, 1)[0][:40] if head.strip() else "an empty file"
        raise BvhError(path, f"not a BVH file (expected HIERARCHY, found {first!r})", line=1)
    if not sep:
        raise BvhError(path, "truncated: no MOTION section", line=head.count("\n") + 1)
    bvh = _parse_hierarchy(path, head)
    motion_line = head.count("\n") + 1
    _parse_motion(path, bvh, body, motion_line)
    return bvh


def _parse_hierarchy(path: Path, head: str) -> Bvh:
    toks = list(_tokens(head))
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: dict[int, np.ndarray] = {}
    pos = 1  # after HIERARCHY
    stack: list[int] = []

    def take(what: str) -> tuple[int, str]:
        nonlocal pos
        if pos >= len(toks):
            raise BvhError(path, f"truncated hierarchy: expected {what}", line=toks[-1][0] if toks else 1)
        item = toks[pos]
        pos += 1
        return item

    def expect(word: str) -> None:
        line, tok = take(word)
        if tok != word:
            raise BvhError(path, f"expected {word!r}, found {tok!r}", line=line)

    def floats(n: int, what: str) -> list[float]:
        out = []
        for _ in range(n):
            line, tok = take(what)
            try:
                v = float(tok)
            except ValueError:
                raise BvhError(path, f"{what}: {tok!r} is not a number", line=line) from None
            if not math.isfinite(v):
                raise BvhError(path, f"{what}: non-finite value {tok!r}", line=line)
            out.append(v)
        return out

    while pos < len(toks):
        line, tok = take("ROOT, JOINT, End Site or }")
        if tok in ("ROOT", "JOINT"):
            if tok == "ROOT" and stack:
                raise BvhError(path, "ROOT inside another joint", line=line)
            if tok == "JOINT" and not stack:
                raise BvhError(path, "JOINT outside ROOT", line=line)
            _, name = take("joint name")
            if name in names:
                raise BvhError(path, f"joint {name!r} defined twice", line=line)
            expect("{")
            expect("OFFSET")
            off = floats(3, f"OFFSET of {name}")
            cline, ctok = take("CHANNELS")
            if ctok != "CHANNELS":
                raise BvhError(path, f"joint {name!r}: expected CHANNELS, found {ctok!r}", line=cline)
            nline, ntok = take("channel count")
            if not _INT.fullmatch(ntok):
                raise BvhError(path, f"joint {name!r}: channel count {ntok!r} is not an integer", line=nline)
            if len(ntok) > 2 or int(ntok) > 6:  # (int() refuses over 4300 digits)
                raise BvhError(path, f"joint {name!r}: {ntok[:12]} channels, at most 6", line=nline)
            chans = tuple(take("channel name")[1] for _ in range(int(ntok)))
            bad = [c for c in chans if c not in _POS and c not in _ROT]
            if bad:
                raise BvhError(path, f"joint {name!r}: unknown channel {bad[0]!r}", line=nline)
            if len(set(chans)) < len(chans):
                raise BvhError(path, f"joint {name!r}: a channel appears twice in {chans}", line=nline)
            if len(names) >= MAX_JOINTS:
                raise BvhError(path, f"more than {MAX_JOINTS} joints", line=line)
            if sum(c in _ROT for c in chans) not in (0, 3):
                raise BvhError(path, f"joint {name!r}: needs 0 or 3 rotation channels, has {chans}", line=nline)
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append(off)
            channels.append(chans)
            stack.append(len(names) - 1)
        elif tok == "End":
            eline, site = take("Site")
            if site != "Site" or not stack:
                raise BvhError(path, "malformed End Site", line=eline)
            expect("{")
            expect("OFFSET")
            end_sites[stack[-1]] = np.array(floats(3, f"End Site OFFSET of {names[stack[-1]]}"))
            expect("}")
        elif tok == "}":
            if not stack:
                raise BvhError(path, "unbalanced '}'", line=line)
            stack.pop()
        else:
            raise BvhError(path, f"unexpected {tok!r} in hierarchy", line=line)
    if stack:
        raise BvhError(path, f"truncated hierarchy: joint {names[stack[-1]]!r} is not closed")
    if not names:
        raise BvhError(path, "no joints in HIERARCHY")
    return Bvh(names, parents, np.array(offsets, dtype=float), channels, 0.0, np.zeros((0, 0)), end_sites, str(path))


def _parse_motion(path: Path, bvh: Bvh, body: str, first_line: int) -> None:
    lines = body.splitlines()
    n_frames = frame_time = None
    k = 0
    while k < len(lines) and (n_frames is None or frame_time is None):
        s = lines[k].strip()
        k += 1
        if not s:
            continue
        key, _, value = s.partition(":")
        try:
            if key.strip() == "Frames":
                if not _INT.fullmatch(value.strip()):
                    raise ValueError(value)
                n_frames = int(value)
            elif key.strip() == "Frame Time":
                frame_time = float(value)
            else:
                raise BvhError(path, f"expected 'Frames:' or 'Frame Time:', found {s[:40]!r}", line=first_line + k - 1)
        except ValueError as e:
            if isinstance(e, BvhError):
                raise
            what = "truncated: no value in" if not value.strip() else "bad header value"
            raise BvhError(path, f"{what} {s[:40]!r}", line=first_line + k - 1) from None
    if n_frames is None or frame_time is None:
        raise BvhError(path, "truncated: missing Frames or Frame Time", line=first_line + k)
    ft_line = first_line + next(i for i in range(k) if lines[i].strip().startswith("Frame Time"))
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise BvhError(
            path,
            f"Frame Time {frame_time:g} s is outside {MIN_FRAME_TIME:g}..{MAX_FRAME_TIME:g} s per frame "
            f"({1 / MAX_FRAME_TIME:g} to {1 / MIN_FRAME_TIME:g} fps); is it a typo?",
            line=ft_line,
        )
    n_channels = sum(len(c) for c in bvh.channels)
    if n_frames > MAX_FRAMES or n_frames * n_channels > MAX_VALUES:
        raise BvhError(
            path,
            f"{n_frames:,} frames x {n_channels} channels is over the limit ({MAX_FRAMES:,} frames, "
            f"{MAX_VALUES:,} values)",
            line=first_line + next(i for i in range(k) if lines[i].strip().startswith("Frames")),
        )
    rows = [(first_line + k + i, ln) for i, ln in enumerate(lines[k:]) if ln.strip()]
    if len(rows) < n_frames:
        raise BvhError(path, f"truncated: header says {n_frames} frames, file has {len(rows)}", frame=len(rows))
    rows = rows[:n_frames]
    split = [ln.split() for _, ln in rows]
    counts = np.fromiter((len(s) for s in split), dtype=np.int64, count=len(split))
    wrong = np.flatnonzero(counts != n_channels)
    if wrong.size:
        f = int(wrong[0])
        raise BvhError(
            path, f"frame has {counts[f]} values, the hierarchy has {n_channels} channels", line=rows[f][0], frame=f
        )
    try:
        motion = np.array(split, dtype=float).reshape(n_frames, n_channels)
    except ValueError:
        for f, toks in enumerate(split):
            for t in toks:
                try:
                    np.array(t, dtype=float)
                except ValueError:
                    raise BvhError(path, f"{t[:40]!r} is not a number", line=rows[f][0], frame=f) from None
        raise BvhError(path, "the motion values are not numbers") from None
    bad = ~np.isfinite(motion)
    if bad.any():
        f, c = (int(v[0]) for v in np.nonzero(bad))
        joint = next(bvh.names[j] for j, cols in enumerate(bvh.channel_columns()) if cols.start <= c < cols.stop)
        raise BvhError(path, f"non-finite value in channel {c} (joint {joint!r})", line=rows[f][0], frame=f)
    bvh.frame_time = frame_time
    bvh.motion = motion


def write_bvh(path: str | Path, bvh: Bvh, precision: int = 10) -> None:
    """Write ``bvh``; values keep ``precision`` significant digits (10 keeps a read-write round trip exact)."""
    children: dict[int, list[int]] = {}
    for j, p in enumerate(bvh.parents):
        children.setdefault(p, []).append(j)
    out: list[str] = ["HIERARCHY"]

    def num(v: float) -> str:
        return f"{v:.{precision}g}"

    def joint(j: int, depth: int) -> None:
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if bvh.parents[j] < 0 else 'JOINT'} {bvh.names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {' '.join(num(v) for v in bvh.offsets[j])}")
        out.append(f"{ind}\tCHANNELS {len(bvh.channels[j])} {' '.join(bvh.channels[j])}".rstrip())
        for c in children.get(j, []):
            joint(c, depth + 1)
        if j in bvh.end_sites:
            out.extend(
                [
                    f"{ind}\tEnd Site",
                    f"{ind}\t{{",
                    f"{ind}\t\tOFFSET {' '.join(num(v) for v in bvh.end_sites[j])}",
                    f"{ind}\t}}",
                ]
            )
        out.append(f"{ind}}}")

    for r in children.get(-1, []):
        joint(r, 0)
    out += ["MOTION", f"Frames: {bvh.frames}", f"Frame Time: {bvh.frame_time:.10g}"]
    out += [" ".join(num(v) for v in row) for row in bvh.motion]
    Path(path).write_text("\n".join(out) + "\n")


def from_transforms(
    names: list[str],
    parents: list[int],
    offsets: np.ndarray,
    local_rot: np.ndarray,
    root_pos: np.ndarray,
    fps: float,
    order: str = "ZXY",
    end_sites: dict[int, np.ndarray] | None = None,
) -> Bvh:
    """A BVH with 6 channels on the root and 3 rotation channels elsewhere, from local rotations."""
    rot_ch = tuple(f"{a}rotation" for a in order)
    channels = [("Xposition", "Yposition", "Zposition") + rot_ch if p < 0 else rot_ch for p in parents]
    euler = quat.to_euler(local_rot, order)  # (T, J, 3)
    cols = []
    for j, p in enumerate(parents):
        if p < 0:
            cols.append(root_pos)
        cols.append(euler[:, j])
    return Bvh(
        list(names),
        list(parents),
        np.asarray(offsets, float),
        channels,
        1.0 / fps,
        np.concatenate(cols, axis=1),
        dict(end_sites or {}),
    )
