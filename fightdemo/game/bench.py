"""Simulation-step benchmark: the whole 30 Hz step for one and two fighters, against the generator call alone."""

from __future__ import annotations

import time

import numpy as np

from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import Models
from fightdemo.game.sim import STAGES, step
from fightdemo.input.command import Command

BUDGET_MS = {1: 2.0, 2: 3.0}  # DESIGN.md / issue budgets for the median step


def _commands(frame: int, n: int) -> list[Command]:
    """Walk, turn, punch and kick in a loop, so every module runs."""
    phase = frame % 120
    move = (0.0, 0.6) if phase < 60 else (0.5, 0.5)
    return [Command(move=move, punch=phase in (20, 21), kick=phase in (80, 81)) for _ in range(n)]


def bench_sim(models: Models, fighters: int = 2, frames: int = 300, warmup: int = 30) -> dict:
    """Median/p95 of the full step and of each stage; the generator call alone at the same batch as the baseline."""
    fs = [new_fighter(models, np.array([0.0, 0.0, 2.5 * k]), np.pi * k, seed=k) for k in range(fighters)]
    totals, cpu, stages = [], [], {s: [] for s in STAGES}
    for frame in range(warmup + frames):
        commands = _commands(frame, fighters)
        t, c = time.perf_counter(), time.process_time()
        fs, info = step(fs, commands, models)
        if frame >= warmup:
            totals.append((time.perf_counter() - t) * 1e3)
            cpu.append((time.process_time() - c) * 1e3)
            for s in STAGES:
                stages[s].append(info.times_ms[s])
    x = np.zeros((fighters, models.generator.n_in), np.float32)
    gen = []
    for _ in range(warmup + frames):
        t = time.perf_counter()
        models.generator.run(x)
        gen.append((time.perf_counter() - t) * 1e3)
    gen_ms = float(np.median(gen[warmup:]))
    step_ms = float(np.median(totals))
    # CPU time of this process per step: what the step costs when no other process takes the cores (wall time
    # includes waiting for them on a shared machine; the networks run on one thread, so the two agree when idle).
    return {"fighters": fighters, "step_median_ms": step_ms, "step_p95_ms": float(np.percentile(totals, 95)),
            "step_cpu_median_ms": float(np.median(cpu)),
            "stages_median_ms": {s: float(np.median(v)) for s, v in stages.items()}, "generator_alone_ms": gen_ms,
            "step_over_generator": step_ms / gen_ms, "budget_ms": BUDGET_MS.get(fighters), "step_over_budget": step_ms / BUDGET_MS.get(fighters, step_ms)}


def format_sim(rows: list[dict]) -> str:
    lines = ["simulation step (shipped models)", f"  {'fighters':>8} {'median ms':>10} {'p95 ms':>8} {'cpu ms':>7} {'generator ms':>13} {'step/gen':>9} "
             f"{'budget':>7} {'step/budget':>11}  stages (median ms)"]
    for r in rows:
        st = " ".join(f"{k} {v:.2f}" for k, v in r["stages_median_ms"].items())
        lines.append(f"  {r['fighters']:>8} {r['step_median_ms']:>10.2f} {r['step_p95_ms']:>8.2f} {r['step_cpu_median_ms']:>7.2f} "
                     f"{r['generator_alone_ms']:>13.2f} "
                     f"{r['step_over_generator']:>9.2f} {r['budget_ms']:>7.1f} {r['step_over_budget']:>11.2f}  {st}")
    return "\n".join(lines)
