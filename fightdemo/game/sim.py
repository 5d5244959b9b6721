"""The fixed-step (30 Hz) simulation, top to bottom, and the headless run driven by an input script.

Per step: input -> behaviour logic -> control modules (locomotion network batched over fighters,
clips) -> control interface (blend ramps, override, additive) -> generator (one call for all
fighters) -> character update (root, FK, foot locks, IK). The same ``step`` serves windowed play.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fightdemo.character import CharacterState, generator_inputs, to_bvh, update_many
from fightdemo.control.locomotion import apply_output, locomotion_input
from fightdemo.game.fighter import Fighter, active_behaviours, new_fighter, plan
from fightdemo.game.models import Models
from fightdemo.input.command import Command
from fightdemo.layering import LayerConfigError, layers_from_state, mix, reload_if_changed, step_blend
from fightdemo.layout import FPS, GENERATOR_OUTPUT
from fightdemo.mocap.bvh import write_bvh
from fightdemo.skeleton import CANONICAL

DT = 1.0 / FPS
STAGES = ("modules", "layering", "inference", "character")


@dataclass
class StepInfo:
    times_ms: dict[str, float]
    behaviours: list[dict[str, float]]  # per fighter: behaviour -> blend weight
    gating: np.ndarray | None  # (fighters, K) expert weights of the generator


def step(fighters: list[Fighter], commands: list[Command], models: Models) -> tuple[list[Fighter], StepInfo]:
    """Advance every fighter by one 30 Hz step."""
    t0 = time.perf_counter()
    planned = [plan(f, c, models) for f, c in zip(fighters, commands, strict=True)]
    x_loc = np.stack([locomotion_input(f.character, f.locomotion, fr) for f, _, _, fr in planned])
    y_loc, _ = models.locomotion.run(x_loc)
    t1 = time.perf_counter()
    futures, staged = [], []
    for (f, series, offsets, future_root), y in zip(planned, y_loc, strict=True):
        loco_series, loco_state = apply_output(y, f.locomotion, future_root)
        series = {**series, "locomotion": loco_series}
        blend = step_blend(f.blend, active_behaviours(f), DT, models.layers)
        futures.append(mix(layers_from_state(blend, series, models.layers, offsets)))
        staged.append(replace(f, locomotion=loco_state, blend=blend))
    x_gen = generator_inputs([f.character for f in staged], futures)
    t2 = time.perf_counter()
    y_gen, gating = models.generator.run(x_gen)
    t3 = time.perf_counter()
    chars = update_many([f.character for f in staged], y_gen)
    out = [replace(f, character=c) for f, c in zip(staged, chars, strict=True)]
    t4 = time.perf_counter()
    times = dict(zip(STAGES, np.diff([t0, t1, t2, t3, t4]) * 1e3, strict=True))
    return out, StepInfo({k: float(v) for k, v in times.items()}, [dict(f.blend.weights) for f in out], gating)


def frame_metrics(frame: int, fighters: list[Fighter], info: StepInfo) -> dict:
    """One JSON line: time, per fighter root, speed, heading, behaviours, contacts, key end effectors; stage timings."""
    rows = []
    for k, f in enumerate(fighters):
        c: CharacterState = f.character
        rows.append({
            "root": [round(float(v), 4) for v in c.root_pos[[0, 2]]],
            "yaw": round(float(c.root_yaw), 4),
            "speed": round(float(np.linalg.norm(c.history.root_vel[-1])), 4),
            "behaviours": {name: round(w, 3) for name, w in info.behaviours[k].items()},
            "feet_locked": [bool(v) for v in c.feet.locked],
            "head_height": round(float(c.positions[CANONICAL.index("Head"), 1]), 4),
            "hips_height": round(float(c.positions[0, 1]), 4),
            "hands": [[round(float(v), 4) for v in c.positions[CANONICAL.index(n)]] for n in ("Hand_L", "Hand_R")],
        })
    return {"frame": frame, "time": round(frame * DT, 4), "fighters": rows, "ms": {k: round(v, 3) for k, v in info.times_ms.items()}}


def run(script, models: Models, frames: int | None = None, out: Path | None = None, export_bvh: Path | None = None,
        fighters: int | None = None, seed: int = 0) -> dict:
    """Run ``script`` (a ScriptInput) headless; JSON lines to ``out``; one BVH per fighter with ``export_bvh``."""
    n = fighters or (2 if 2 in script.fighters() else 1)
    start = [np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 2.5])]
    yaws = [0.0, np.pi]
    fs = [new_fighter(models, start[k], yaws[k], seed=seed + k) for k in range(n)]
    frames = frames or script.frames
    motion: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in fs]
    totals = []
    sink = open(out, "w") if out else None  # noqa: SIM115
    last_error = ""
    try:
        for frame in range(frames):
            try:
                models.layers = reload_if_changed(models.layers)
            except LayerConfigError as e:  # a half-saved edit: keep the old masks, say why once per change
                if str(e) != last_error:
                    print(f"layer masks not reloaded: {e}", file=sys.stderr)
                    last_error = str(e)
            script.poll()
            commands = [script.command(k + 1, frame) for k in range(n)]
            t = time.perf_counter()
            fs, info = step(fs, commands, models)
            totals.append((time.perf_counter() - t) * 1e3)
            for k, f in enumerate(fs):
                motion[k].append((f.character.rotations.copy(), f.character.positions.copy()))
            if sink:
                sink.write(json.dumps(frame_metrics(frame, fs, info)) + "\n")
    finally:
        if sink:
            sink.close()
    if export_bvh:
        for k, m in enumerate(motion):
            rot, pos = np.stack([r for r, _ in m]), np.stack([p for _, p in m])
            path = export_bvh if n == 1 else export_bvh.with_name(f"{export_bvh.stem}_fighter{k + 1}{export_bvh.suffix}")
            write_bvh(path, to_bvh((rot, pos), scale=100.0), precision=7)
    finite = all(np.isfinite(f.character.positions).all() for f in fs)
    return {"frames": frames, "fighters": n, "step_ms_median": float(np.median(totals)), "step_ms_p95": float(np.percentile(totals, 95)),
            "finite": finite, "final_roots": [f.character.root_pos[[0, 2]].round(3).tolist() for f in fs]}


assert GENERATOR_OUTPUT.part("pose").shape[0] == len(CANONICAL.names)
