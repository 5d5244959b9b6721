"""Simulation-step benchmark: the whole 30 Hz step for one and two fighters, against the generator call alone."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from fightdemo.game.fighter import start_fighters
from fightdemo.game.models import Models
from fightdemo.game.sim import STAGES, step
from fightdemo.input.command import Command

BUDGET_MS = {1: 2.0, 2: 3.0}  # DESIGN.md / issue budgets for the median step


def _commands(frame: int, n: int) -> list[Command]:
    """Walk, turn, punch and kick in a loop, so every module runs."""
    phase = frame % 120
    move = (0.0, 0.6) if phase < 60 else (0.5, 0.5)
    return [Command(move=move, punch=phase in (20, 21), kick=phase in (80, 81)) for _ in range(n)]


class _Recorder:
    """A network whose calls pass through and are kept, in order, for :class:`_Replay`."""

    def __init__(self, net) -> None:
        self.net, self.outputs = net, []

    def run(self, x):
        y = self.net.run(x)
        self.outputs.append(y)
        return y


class _Replay:
    """A stand-in network that returns recorded outputs in order instead of running."""

    def __init__(self, outputs: list) -> None:
        self.outputs, self.next = outputs, 0

    def run(self, x):
        self.next += 1
        return self.outputs[self.next - 1]


def bench_sims(
    models: Models, counts: tuple[int, ...] = (1, 2), rounds: int = 4, frames: int = 150, warmup: int = 30
) -> list[dict]:
    """Median/p95 of the full step and of each stage for each fighter count, timed in ``rounds`` alternating blocks
    of ``frames`` steps.

    This machine's speed moves with what else its host runs, by up to 2x within seconds; alternating the
    fighter counts and the baselines block by block lets every figure see the same spells. The baselines: the
    generator call and the locomotion network call alone (back to back), and the same steps again with both
    networks' outputs replayed from the timed block instead of computed (the motion is the same: the step is
    deterministic), which splits the step into its network calls as they cost inside the loop and the rest.
    """
    runs = {
        n: {
            "fs": start_fighters(models, n),
            "replay_fs": start_fighters(models, n),
            "frame": 0,
            "totals": [],
            "cpu": [],
            "stages": {s: [] for s in STAGES},
            "gen": [],
            "loco": [],
            "replayed": [],
        }
        for n in counts
    }
    for rnd in range(rounds):
        for n, r in runs.items():
            x = np.zeros((n, models.generator.n_in), np.float32)
            xl = np.zeros((n, models.locomotion.n_in), np.float32)
            gen, loco = _Recorder(models.generator), _Recorder(models.locomotion)
            recording = replace(models, generator=gen, locomotion=loco)
            steps = frames + (warmup if rnd == 0 else 0)
            for i in range(steps):
                commands = _commands(r["frame"] + i, n)
                t, c = time.perf_counter(), time.process_time()
                r["fs"], info = step(r["fs"], commands, recording)
                if rnd > 0 or i >= warmup:
                    r["totals"].append((time.perf_counter() - t) * 1e3)
                    r["cpu"].append((time.process_time() - c) * 1e3)
                    for s in STAGES:
                        r["stages"][s].append(info.times_ms[s])
            replaying = replace(models, generator=_Replay(gen.outputs), locomotion=_Replay(loco.outputs))
            for i in range(steps):
                t = time.perf_counter()
                r["replay_fs"], _ = step(r["replay_fs"], _commands(r["frame"] + i, n), replaying)
                if rnd > 0 or i >= warmup:
                    r["replayed"].append((time.perf_counter() - t) * 1e3)
            r["frame"] += steps
            for net, key, xin in ((models.generator, "gen", x), (models.locomotion, "loco", xl)):
                for _ in range(frames // 3):
                    t = time.perf_counter()
                    net.run(xin)
                    r[key].append((time.perf_counter() - t) * 1e3)
    out = []
    for n, r in runs.items():
        gen_ms, step_ms, rest_ms = (
            float(np.median(r["gen"])),
            float(np.median(r["totals"])),
            float(np.median(r["replayed"])),
        )
        # CPU time of this process per step: what the step costs when no other process takes the cores (wall time
        # includes waiting for them on a shared machine; the generator's second thread adds its own CPU time).
        out.append(
            {
                "fighters": n,
                "step_median_ms": step_ms,
                "step_p95_ms": float(np.percentile(r["totals"], 95)),
                "step_cpu_median_ms": float(np.median(r["cpu"])),
                "steps": len(r["totals"]),
                "rounds": rounds,
                "stages_median_ms": {s: float(np.median(v)) for s, v in r["stages"].items()},
                "generator_alone_ms": gen_ms,
                "locomotion_alone_ms": float(np.median(r["loco"])),
                "without_networks_ms": rest_ms,
                "networks_in_loop_ms": step_ms - rest_ms,
                "replay_same_motion": all(
                    np.array_equal(a.character.positions, b.character.positions)
                    for a, b in zip(r["fs"], r["replay_fs"], strict=True)
                ),
                "step_over_generator": step_ms / gen_ms,
                "budget_ms": BUDGET_MS.get(n),
                "step_over_budget": step_ms / BUDGET_MS.get(n, step_ms),
            }
        )
    return out


def format_sim(rows: list[dict]) -> str:
    lines = [
        f"simulation step (shipped models; {rows[0]['steps']} steps per fighter count in {rows[0]['rounds']} "
        "alternating rounds)",
        f"  {'fighters':>8} {'median ms':>10} {'p95 ms':>8} {'cpu ms':>7} {'generator ms':>13} {'step/gen':>9} "
        f"{'budget':>7} {'step/budget':>11}  stages (median ms)",
    ]
    for r in rows:
        st = " ".join(f"{k} {v:.2f}" for k, v in r["stages_median_ms"].items())
        lines.append(
            f"  {r['fighters']:>8} {r['step_median_ms']:>10.2f} {r['step_p95_ms']:>8.2f} "
            f"{r['step_cpu_median_ms']:>7.2f} "
            f"{r['generator_alone_ms']:>13.2f} "
            f"{r['step_over_generator']:>9.2f} {r['budget_ms']:>7.1f} {r['step_over_budget']:>11.2f}  {st}"
        )
    lines.append(
        "  the same steps with both networks' outputs replayed (no network call), and the calls alone, back to back:"
    )
    for r in rows:
        alone = r["generator_alone_ms"] + r["locomotion_alone_ms"]
        lines.append(
            f"  {r['fighters']:>8} without the networks {r['without_networks_ms']:.2f} ms; the two calls "
            f"{r['networks_in_loop_ms']:.2f} ms "
            f"inside the loop, {alone:.2f} ms alone (generator {r['generator_alone_ms']:.2f}, locomotion "
            f"{r['locomotion_alone_ms']:.2f})"
            + ("" if r["replay_same_motion"] else "  WARNING: the replayed motion differs, so this split is not valid")
        )
    return "\n".join(lines)
