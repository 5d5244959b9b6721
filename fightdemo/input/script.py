"""Input scripts: per-fighter timelines of stick and button events (TOML), for headless runs and CI.

Format (also in ``assets/scripts/README.md``)::

    name = "showcase"           # optional, shown in logs
    description = "..."         # optional
    fps = 30                    # optional (default 30, at most 1000): converts `at` seconds to simulation frames
    duration = 25.0             # optional, seconds (at most a day); default: one second past the last event
    seed = 0                    # optional: the fighters' seed a run uses unless --seed is given (replays set it)

    [[fighter1]]                # fighter 1's events in time order (fighter2 likewise; either may be absent)
    at = 0.0                    # when, in seconds (rounded to the nearest frame) - or `frame = 0`, not both
    move = [0.0, 1.0]           # left stick, x right / y forward, each in [-1, 1]; held until changed
    aim = [0.3, 0.0]            # right stick (the additive offset), each in [-1, 1]; held until changed
    press = "punch"             # down for this one frame only: a string or a list of buttons
    hold = "sprint"             # down from this frame on ...
    release = "sprint"          # ... until released here ("all" releases every held button)
    ai = true                   # hand this fighter to the opponent AI from here on (false takes it back)

Buttons: punch, kick, signature, avoid, advanced_l, advanced_r (the triggers, read fully pulled),
sprint, pause. Each event needs a time and at least one action. Times must not decrease; events on the
same frame apply in file order, and within one event release, then hold, then press. Before a
fighter's first event it is idle. A press is one frame long, so two presses of one button need at
least one frame between them (presses on frames 10 and 11 read as one press held for two frames).

Errors are :class:`ScriptError` naming the file, the event (``fighter1[3]`` = fighter 1's fourth
event) and the field. :func:`random_script` builds a seeded random script (a dict in this format) for
long random-input tests.
"""

from __future__ import annotations

import bisect
import math
import random
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from fightdemo import resources
from fightdemo.input.command import BUTTONS, Command

SCRIPTS_DIR = resources.scripts_dir()
FIGHTERS = (1, 2)
DEFAULT_FPS = 30
MAX_FPS = 1000
MAX_SECONDS = 24 * 3600.0  # a script (and any event time) at most a day long
TOP_KEYS = ("name", "description", "fps", "duration", "seed", "fighter1", "fighter2")
EVENT_KEYS = ("at", "frame", "move", "aim", "press", "hold", "release", "ai")
ACTION_KEYS = ("move", "aim", "press", "hold", "release", "ai")
ATTACKS = ("punch", "kick", "signature", "avoid", "advanced_l", "advanced_r")


class ScriptError(ValueError):
    """A malformed input script; the message names the file, event and field."""


def _is_number(v: Any) -> bool:
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an int too large for a float (TOML integers have no limit in tomllib)
        return False


@dataclass(frozen=True)
class _State:
    move: tuple[float, float] = (0.0, 0.0)
    aim: tuple[float, float] = (0.0, 0.0)
    held: frozenset[str] = frozenset()
    ai: bool = False

    def command(self, presses: frozenset[str] = frozenset()) -> Command:
        down = self.held | presses
        flags = {b: b in down for b in BUTTONS}
        return Command(
            move=self.move,
            aim=self.aim,
            trigger_l=float(flags["advanced_l"]),
            trigger_r=float(flags["advanced_r"]),
            ai=self.ai,
            **flags,
        )


@dataclass(frozen=True)
class _Event:
    frame: int
    move: tuple[float, float] | None
    aim: tuple[float, float] | None
    press: frozenset[str]
    hold: frozenset[str]
    release: frozenset[str]
    ai: bool | None


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, msg: str) -> ScriptError:
        return ScriptError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def stick(self, where: str, key: str, v: Any) -> tuple[float, float]:
        if not (isinstance(v, list) and len(v) == 2 and all(_is_number(c) for c in v)):
            raise self.fail(where, f"'{key}' must be [x, y], two numbers in [-1, 1], got {v!r}")
        if not all(-1.0 <= c <= 1.0 for c in v):
            raise self.fail(where, f"'{key}' = {v!r} is outside [-1, 1]")
        return (float(v[0]), float(v[1]))

    def buttons(self, where: str, key: str, v: Any) -> frozenset[str]:
        names = [v] if isinstance(v, str) else v
        if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
            raise self.fail(where, f"'{key}' must be a button name or a list of them, got {v!r}")
        allowed = BUTTONS + (("all",) if key == "release" else ())
        for n in names:
            if n not in allowed:
                raise self.fail(where, f"unknown button {n!r} in '{key}' (buttons: {', '.join(allowed)})")
        return frozenset(BUTTONS if "all" in names else names)

    def event(self, where: str, e: Any, fps: float) -> tuple[float, _Event]:
        if not isinstance(e, dict):
            raise self.fail(where, f"an event must be a table, got {e!r}")
        for k in e:
            if k not in EVENT_KEYS:
                raise self.fail(where, f"unknown key {k!r} (event keys: {', '.join(EVENT_KEYS)})")
        if ("at" in e) == ("frame" in e):
            raise self.fail(
                where, "needs exactly one of 'at' (seconds) or 'frame'" + (", not both" if "at" in e else "")
            )
        if "at" in e:
            if not (_is_number(e["at"]) and 0 <= e["at"] <= MAX_SECONDS):
                raise self.fail(where, f"'at' must be a number of seconds in 0..{MAX_SECONDS:g}, got {e['at']!r}")
            t = e["at"] * fps
        else:
            last = math.floor(MAX_SECONDS * fps)
            if not (isinstance(e["frame"], int) and not isinstance(e["frame"], bool) and 0 <= e["frame"] <= last):
                raise self.fail(where, f"'frame' must be an integer in 0..{last}, got {e['frame']!r}")
            t = float(e["frame"])
        if not any(k in e for k in ACTION_KEYS):
            raise self.fail(where, f"event has no action (one of: {', '.join(ACTION_KEYS)})")
        if "ai" in e and not isinstance(e["ai"], bool):
            raise self.fail(where, f"'ai' must be true or false, got {e['ai']!r}")
        return t, _Event(
            frame=math.floor(t + 0.5),
            move=self.stick(where, "move", e["move"]) if "move" in e else None,
            aim=self.stick(where, "aim", e["aim"]) if "aim" in e else None,
            press=self.buttons(where, "press", e["press"]) if "press" in e else frozenset(),
            hold=self.buttons(where, "hold", e["hold"]) if "hold" in e else frozenset(),
            release=self.buttons(where, "release", e["release"]) if "release" in e else frozenset(),
            ai=e.get("ai"),
        )


def _read(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise ScriptError(f"{path}: cannot read input script: {e.strerror or e}") from e
    except ValueError as e:  # TOMLDecodeError, UnicodeDecodeError, or an integer of over 4300 digits
        raise ScriptError(f"{path}: not valid TOML: {str(e)[:200]}") from e


class ScriptInput:
    """A parsed input script; ``command(fighter, frame)`` is a pure lookup (same script, same commands).

    As an :class:`InputSource`, ``poll()`` advances an internal frame counter (the first poll is frame 0)
    and ``command(fighter)`` reads that frame. :attr:`frames` is the script's length in frames.
    """

    def __init__(self, script: str | Path | Mapping[str, Any], source: str | None = None) -> None:
        if isinstance(script, str | Path):
            source = source or str(script)
            data = _read(Path(script))
        elif isinstance(script, Mapping):
            data = dict(script)
            source = source or f"<script {data.get('name', '')!s}>".replace(" >", ">")
        else:
            raise TypeError(f"ScriptInput takes a path or a dict, got {type(script).__name__}")
        self.source = source
        check = _Checker(source)
        for k in data:
            if k not in TOP_KEYS:
                raise check.fail("", f"unknown top-level key {k!r} (allowed: {', '.join(TOP_KEYS)})")
        self.name = data.get("name", "")
        if not isinstance(self.name, str):
            raise check.fail("name", f"must be a string, got {self.name!r}")
        self.seed = data.get("seed")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise check.fail("seed", f"must be an integer, got {self.seed!r}")
        if self.seed is not None and not 0 <= self.seed < 2**63:
            raise check.fail("seed", "must be in 0..2**63-1")
        self.fps = data.get("fps", DEFAULT_FPS)
        if not (_is_number(self.fps) and 0 < self.fps <= MAX_FPS):
            raise check.fail("fps", f"must be a number in (0, {MAX_FPS}], got {self.fps!r}")
        self._timelines = {f: self._compile(check, f, data.get(f"fighter{f}", [])) for f in FIGHTERS}
        last = max((tl[0][-1] for tl in self._timelines.values() if tl[0]), default=-1)
        duration = data.get("duration")
        if duration is None:
            self.frames = last + 1 + int(round(self.fps))
        else:
            if not (_is_number(duration) and 0 < duration <= MAX_SECONDS):
                raise check.fail("duration", f"must be a number of seconds in (0, {MAX_SECONDS:g}], got {duration!r}")
            self.frames = math.ceil(duration * self.fps - 1e-9)
            if self.frames <= last:
                raise check.fail(
                    "duration", f"{duration} s ({self.frames} frames) ends before the last event at frame {last}"
                )
        self.frame = -1

    def _compile(self, check: _Checker, fighter: int, events: Any) -> tuple[list[int], list[Command], list[Command]]:
        key = f"fighter{fighter}"
        if not isinstance(events, list):
            raise check.fail(key, f"must be an array of tables ([[{key}]] blocks), got {events!r}")
        frames: list[int] = []
        at_frame: list[Command] = []  # the command on a keyframe (with its one-frame presses)
        after: list[Command] = []  # the command on the frames after it
        state, presses, prev_t = _State(), frozenset(), -1.0
        for i, raw in enumerate(events):
            where = f"{key}[{i}]"
            t, e = check.event(where, raw, self.fps)
            if t < prev_t:
                raise check.fail(
                    where,
                    f"times must not decrease: this event is at frame {t:g}, the previous one at frame {prev_t:g}",
                )
            prev_t = t
            if frames and frames[-1] == e.frame:
                frames.pop(), at_frame.pop(), after.pop()
            else:
                presses = frozenset()
            held = (state.held - e.release) | e.hold
            state = replace(
                state,
                move=e.move if e.move is not None else state.move,
                aim=e.aim if e.aim is not None else state.aim,
                held=held,
                ai=e.ai if e.ai is not None else state.ai,
            )
            presses = (presses - e.release) | e.press
            frames.append(e.frame)
            at_frame.append(state.command(presses))
            after.append(state.command())
        return frames, at_frame, after

    def command(self, fighter: int, frame: int | None = None) -> Command:
        """Fighter ``fighter``'s command at ``frame`` (default: the frame reached by :meth:`poll`)."""
        if fighter not in self._timelines:
            raise ValueError(f"fighter must be one of {FIGHTERS}, got {fighter!r}")
        frame = self.frame if frame is None else frame
        if frame < 0:
            raise ValueError(f"{self.source}: frame must be >= 0 (call poll() first), got {frame}")
        frames, at_frame, after = self._timelines[fighter]
        i = bisect.bisect_right(frames, frame) - 1
        if i < 0:
            return Command.idle()
        return at_frame[i] if frames[i] == frame else after[i]

    def poll(self) -> None:
        self.frame += 1

    def fighters(self) -> tuple[int, ...]:
        """The fighters this script gives any event to."""
        return tuple(f for f, (frames, _, _) in self._timelines.items() if frames)

    def done(self) -> bool:
        """Whether :meth:`poll` has moved past the script's last frame."""
        return self.frame >= self.frames


def random_script(
    seconds: float,
    seed: int = 0,
    fps: int = DEFAULT_FPS,
    fighters: tuple[int, ...] = FIGHTERS,
    ai_fighters: tuple[int, ...] = (),
) -> dict:
    """A seeded random script (dict in the TOML format) of ``seconds``: stick moves, aim offsets, attack presses,
    sprints.

    Deterministic for a given seed (stdlib ``random.Random``). Events are 3-30 frames apart, so every
    press is a separate press edge; pause is never pressed. ``ai_fighters`` get ``ai = true`` at frame 0.
    """
    rng = random.Random(seed)
    total = math.ceil(seconds * fps)
    script: dict[str, Any] = {"name": f"random-{seed}", "fps": fps, "duration": float(seconds)}
    for f in fighters:
        events: list[dict[str, Any]] = []
        frame, sprinting = 0, False
        while frame < total:
            e: dict[str, Any] = {"frame": frame}
            if frame == 0 and f in ai_fighters:
                e["ai"] = True
            if rng.random() < 0.4:
                angle, mag = rng.uniform(-math.pi, math.pi), rng.choice((0.0, 0.3, 0.7, 1.0))
                e["move"] = [round(mag * math.sin(angle), 3), round(mag * math.cos(angle), 3)]
            if rng.random() < 0.1:
                e["aim"] = (
                    [0.0, 0.0] if rng.random() < 0.3 else [round(rng.uniform(-1, 1), 3), round(rng.uniform(-1, 1), 3)]
                )
            if rng.random() < 0.45:
                e["press"] = rng.choice(ATTACKS)
            if rng.random() < 0.08:
                e["release" if sprinting else "hold"] = "sprint"
                sprinting = not sprinting
            if len(e) == 1:
                e["move"] = [0.0, 0.0]
            events.append(e)
            frame += rng.randint(3, 30)
        script[f"fighter{f}"] = events
    return script
