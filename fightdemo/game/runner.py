"""The headless run: an input script through the step (or the match around it), JSON lines, BVH, the summary.

``fightdemo run`` and every evaluation that plays a script call :func:`run`; :func:`summarise` is its summary (the
motion hash, step times, the combat numbers), shared with the batched matches of :mod:`fightdemo.game.matches`.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from fightdemo.character import CharacterState, to_bvh
from fightdemo.game import match as mt
from fightdemo.game.fighter import Fighter, start_fighters
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.game.sim import DT, StepInfo, step
from fightdemo.game.summary import combat_summary, stumble_agreement
from fightdemo.input.command import Command
from fightdemo.layering import LayerConfigError, reload_if_changed
from fightdemo.mocap.bvh import write_bvh
from fightdemo.skeleton import CANONICAL

TIMING_KEYS = ("step_ms_median", "step_ms_p95")  # the summary fields that move with the host


def frame_metrics(frame: int, fighters: list[Fighter], info: StepInfo) -> dict:
    """One JSON line: time, per fighter root, speed, heading, behaviours, contacts, key end effectors; stage timings."""
    rows = []
    for k, f in enumerate(fighters):
        c: CharacterState = f.character
        rows.append(
            {
                "root": [round(float(v), 4) for v in c.root_pos[[0, 2]]],
                "yaw": round(float(c.root_yaw), 4),
                "speed": round(float(np.linalg.norm(c.history.root_vel[-1])), 4),
                "behaviours": {name: round(w, 3) for name, w in info.behaviours[k].items()},
                "feet_locked": [bool(v) for v in c.feet.locked],
                "head_height": round(float(c.positions[CANONICAL.index("Head"), 1]), 4),
                "hips_height": round(float(c.positions[0, 1]), 4),
                "hands": [[round(float(v), 4) for v in c.positions[CANONICAL.index(n)]] for n in ("Hand_L", "Hand_R")],
            }
        )
    return {
        "frame": frame,
        "time": round(frame * DT, 4),
        "fighters": rows,
        "ms": {k: round(v, 3) for k, v in info.times_ms.items()},
    }


def reload_layers(models: Models, last_error: str = "") -> str:
    """Re-read the layer masks when their file changed (a designer's live edit). A half-saved edit keeps the old
    masks and is reported once per distinct error; returns the error shown last."""
    try:
        models.layers = reload_if_changed(models.layers)
    except LayerConfigError as e:
        if str(e) != last_error:
            print(f"layer masks not reloaded: {e}", file=sys.stderr)
        return str(e)
    return last_error


def run(
    script,
    models: Models,
    frames: int | None = None,
    out: Path | None = None,
    export_bvh: Path | None = None,
    fighters: int | None = None,
    seed: int = 0,
    targeting: bool = True,
    ai_both: bool = False,
    on_motion: Callable[[list[tuple[np.ndarray, np.ndarray]]], None] | None = None,
    rules: Rules | None = None,
    replay: Path | None = None,
    ai_levels: tuple[str, ...] = (),
) -> dict:
    """Run ``script`` (a ScriptInput) headless; JSON lines to ``out``; one BVH per fighter with ``export_bvh``;
    ``on_motion`` gets each fighter's global rotations (T, 21, 4) and positions (T, 21, 3) (e.g. the glTF export).

    ``targeting=False`` plays strikes as cut from their clips (no redirect onto the opponent); ``ai_both`` hands both
    fighters to the opponent AI whatever the script says. Two fighters add the combat summary (:func:`combat_summary`).
    ``rules`` (a :class:`fightdemo.game.rules.Rules`, two fighters) plays a match (:mod:`fightdemo.game.match`) that
    ends the run when it is over; the summary and JSON lines then carry its health, round, timer and winner.
    ``replay`` writes every fighter's per-frame commands (the AI's included) as an input script that reproduces the run.
    ``ai_levels``: the opponent AI's difficulty per fighter (:data:`fightdemo.game.ai.LEVELS`), default normal.
    """
    n = fighters or (2 if 2 in script.fighters() or ai_both else 1)
    fs = start_fighters(models, n, seed, ai_levels)
    match = None
    if rules is not None and n == 2:
        match = mt.new_match(rules)
    recorded: list[list[Command]] = []
    frames = frames or script.frames
    motion: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in fs]
    totals, roots, events, pens = [], [], [], []
    sink = open(out, "w") if out else None  # noqa: SIM115
    last_error = ""
    try:
        for frame in range(frames):
            last_error = reload_layers(models, last_error)
            script.poll()
            commands = [script.command(k + 1, frame) for k in range(n)]
            if ai_both:
                commands = [replace(c, ai=True) for c in commands]
            t = time.perf_counter()
            if match is None:
                fs, info = step(fs, commands, models, targeting=targeting)
                stepped = True
            else:
                match, fs, info, stepped = mt.match_step(match, fs, commands, models, rules, seed, targeting)
            if stepped:  # a hit-stop frame runs no step
                totals.append((time.perf_counter() - t) * 1e3)
            recorded.append([f.command for f in fs] if stepped else commands)
            roots.append([f.character.root_pos.copy() for f in fs])
            events += [{**e, "frame": frame} for e in info.events]
            if info.penetration is not None:
                pens.append(info.penetration)
            for k, f in enumerate(fs):
                motion[k].append((f.character.rotations.copy(), f.character.positions.copy()))
            if sink:
                row = frame_metrics(frame, fs, info)
                row["events"] = info.events
                if match is not None:
                    row["match"] = mt.match_row(match)
                sink.write(json.dumps(row) + "\n")
            if match is not None and match.over:
                frames = frame + 1
                break
    finally:
        if sink:
            sink.close()
    if export_bvh:
        for k, m in enumerate(motion):
            rot, pos = np.stack([r for r, _ in m]), np.stack([p for _, p in m])
            path = (
                export_bvh if n == 1 else export_bvh.with_name(f"{export_bvh.stem}_fighter{k + 1}{export_bvh.suffix}")
            )
            write_bvh(path, to_bvh((rot, pos), scale=100.0), precision=7)
    if on_motion:
        on_motion([(np.stack([r for r, _ in m]), np.stack([p for _, p in m])) for m in motion])
    if replay:
        from fightdemo.input.replay import write_replay

        write_replay(replay, recorded, name=f"replay of {script.source}", seed=seed)
    summary = summarise(
        frames, fs, [np.stack([p for _, p in m]) for m in motion], totals, roots, events, pens, targeting
    )
    if match is not None:
        summary["match"] = mt.match_summary(match)
    return summary


def summarise(
    frames: int,
    fighters: list[Fighter],
    positions: list[np.ndarray],
    totals: list[float],
    roots: list[list[np.ndarray]],
    events: list[dict],
    pens: list[tuple[float, float]],
    targeting: bool,
) -> dict:
    """The summary of a run: motion hash, step times, final roots; with two fighters the combat summary.

    ``positions``: per fighter its world joint positions (frames, 21, 3); ``totals`` the step times (ms); ``roots``
    per frame every fighter's root; ``events`` every step's events with their frame; ``pens`` the torso overlaps.
    """
    n = len(fighters)
    finite = all(np.isfinite(f.character.positions).all() for f in fighters)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in positions)).hexdigest()
    summary = {
        "frames": frames,
        "fighters": n,
        "motion_sha256": digest,
        "step_ms_median": float(np.median(totals)),
        "step_ms_p95": float(np.percentile(totals, 95)),
        "finite": finite,
        "final_roots": [f.character.root_pos[[0, 2]].round(3).tolist() for f in fighters],
    }
    if n == 2:
        strikes = [e for e in events if e["type"] == "strike"]
        strikes += [
            {
                "type": "strike",
                "fighter": k + 1,
                **{x: getattr(e, x) for x in ("kind", "in_range", "hit", "reacted", "blocked", "interrupted")},
            }
            for k, f in enumerate(fighters)
            for e in f.engaged.values()
        ]  # still playing at the end
        hits = [e for e in events if e["type"] == "hit"]
        agree = stumble_agreement(
            [(e["frame"], e["defender"] - 1, np.array(e["velocity"])) for e in hits], np.array(roots)
        )
        summary["targeting"] = targeting
        summary |= combat_summary(strikes, hits, [e for e in events if e["type"] == "avoid"], agree, pens)
        summary["bone_length_error_max_m"] = bone_length_error(positions)
    return summary


def bone_length_error(positions: list[np.ndarray]) -> float:
    """Largest deviation (m) of any bone's length from the canonical skeleton over the run (per fighter: (frames, 21,
    3))."""
    parents, offsets = np.array(CANONICAL.parents), CANONICAL.offsets
    child = np.flatnonzero(parents >= 0)
    rest = np.linalg.norm(offsets[child], axis=-1)
    worst = 0.0
    for pos in positions:
        worst = max(worst, float(np.abs(np.linalg.norm(pos[:, child] - pos[:, parents[child]], axis=-1) - rest).max()))
    return worst
