"""Replays: every fighter's per-frame commands written as an input script (TOML) that :class:`ScriptInput` reads back.

The commands are the ones the step acted on, the opponent AI's included (written as plain input, ``ai`` off), so a
replay reproduces the run bit for bit without the AI's random choices. Each change of a stick or a button becomes one
event: sticks as ``move``/``aim``, buttons as ``hold``/``release`` (so a button held for several frames stays one
press). Pause is left out (a replay in the window must not pause it); analog triggers are stored as pulled or not,
which is all the game reads of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from fightdemo.input.command import BUTTONS, Command

REPLAY_BUTTONS = tuple(b for b in BUTTONS if b != "pause")


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float | int):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def replay_script(
    commands: Sequence[Sequence[Command]], name: str = "replay", fps: int = 30, seed: int | None = None
) -> dict:
    """The input script (a dict in the TOML format) of per-frame commands ``commands[frame][fighter]``; ``seed``, the
    run's fighter seed, is stored so that a replay run without --seed uses it."""
    if not commands:
        raise ValueError("a replay needs at least one frame")
    n = len(commands[0])
    script: dict = {"name": name, "fps": fps, "duration": len(commands) / fps}
    if seed is not None:
        script["seed"] = seed
    for k in range(n):
        events, move, aim, held = [], (0.0, 0.0), (0.0, 0.0), frozenset()
        for frame, row in enumerate(commands):
            c = row[k]
            e: dict = {"frame": frame}
            if c.move != move:
                e["move"], move = list(c.move), c.move
            if c.aim != aim:
                e["aim"], aim = list(c.aim), c.aim
            down = frozenset(b for b in REPLAY_BUTTONS if getattr(c, b))
            if held - down:
                e["release"] = sorted(held - down)
            if down - held:
                e["hold"] = sorted(down - held)
            held = down
            if len(e) > 1:
                events.append(e)
        script[f"fighter{k + 1}"] = events
    return script


def script_toml(script: dict) -> str:
    """TOML text of an input-script dict (top-level values, then one ``[[fighterN]]`` block per event)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in script.items() if not k.startswith("fighter")]
    for k, events in script.items():
        if k.startswith("fighter"):
            for e in events:
                lines += ["", f"[[{k}]]"] + [f"{key} = {_toml_value(v)}" for key, v in e.items()]
    return "\n".join(lines) + "\n"


def write_replay(
    path: str | Path, commands: Sequence[Sequence[Command]], name: str = "replay", seed: int | None = None
) -> Path:
    """Write ``commands[frame][fighter]`` to ``path`` as an input script; ``fightdemo run --script`` replays it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "# A replay written by fightdemo: every fighter's commands per frame (fightdemo/input/replay.py).\n"
    path.write_text(header + script_toml(replay_script(commands, name, seed=seed)))
    return path
