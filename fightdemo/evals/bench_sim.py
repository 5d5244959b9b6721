"""Simulation-step benchmark: the 30 Hz step for one and two fighters against its own network calls, and many
matches stepped together.

Every goal is a ratio between figures timed in the same run, so that the speed of this shared host cancels out: the
step against its network calls made back to back, the calls as they cost inside the loop against the same calls
alone, the CPU time per step against its wall time, and the cost of an added match against its share of the batched
network calls. ``baseline``: an older checkout timed in the same run, one round of its own ``fightdemo bench --only
sim`` (a subprocess) between this code's rounds.
"""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fightdemo.game.fighter import start_fighters
from fightdemo.game.models import Models
from fightdemo.game.sim import DT, STAGES, step, step_groups
from fightdemo.input.command import Command

GOALS = {"step_over_calls": 2.0, "inside_over_alone": 1.3, "cpu_over_wall": 1.5, "added_match_over_share": 2.0}
MATCHES = (1, 4, 16, 64)
ROLLBACK_FRAMES = 4  # netplay's prediction window: the most a rollback re-simulates
BUSY_LOAD = 1.2  # load average above which a row is marked: the host was running something else


def _load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:  # not on every platform
        return float("nan")


def _rollback_round(models: Models, r: dict, frames: int) -> None:
    """A two-fighter match (AI against AI): every frame a snapshot, then the state ROLLBACK_FRAMES frames back restored
    and those frames re-simulated, as netplay does on a late input; times kept in ``r``."""
    from fightdemo.game.rollback import advance
    from fightdemo.game.snapshot import capture, load_state, save_state

    ai = [Command(ai=True), Command(ai=True)]
    for _ in range(frames):
        t = time.perf_counter()
        blob = save_state(r["state"])
        r["save"].append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        r["snaps"] = (r["snaps"] + [capture(r["state"])])[-ROLLBACK_FRAMES:]
        r["capture"].append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        load_state(blob)
        r["load"].append((time.perf_counter() - t) * 1e3)
        r["bytes"] = len(blob)
        t = time.perf_counter()
        r["state"], _, _ = advance(r["state"], ai, models, rematch=True)
        r["step"].append((time.perf_counter() - t) * 1e3)
        if len(r["snaps"]) == ROLLBACK_FRAMES:
            t = time.perf_counter()
            st = capture(r["snaps"][0])  # as netplay restores: the in-memory capture
            for _ in range(ROLLBACK_FRAMES):
                st, _, _ = advance(st, ai, models, rematch=True)
            r["rollback"].append((time.perf_counter() - t) * 1e3)
            if save_state(st) != save_state(r["state"]):
                r["same"] = False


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


def _calls_alone(models: Models, batch: int, calls: int) -> tuple[list[float], list[float]]:
    """Wall times (ms) of the generator and of the locomotion network called back to back at ``batch`` rows."""
    out = []
    for net in (models.generator, models.locomotion):
        x, ts = np.zeros((batch, net.n_in), np.float32), []
        for _ in range(calls):
            t = time.perf_counter()
            net.run(x)
            ts.append((time.perf_counter() - t) * 1e3)
        out.append(ts)
    return out[0], out[1]


def _calls_after_wait(models: Models, batch: int, calls: int, wait_ms: float) -> list[float]:
    """Wall times (ms) of the generator and locomotion calls at ``batch`` rows, each pair after ``wait_ms`` of
    busy-waiting (a loop on the clock that touches next to no memory): what the calls cost after as long away from them
    as the rest of the step takes, without the step's own work. On a host whose caches other processes share, this
    alone makes the calls slower than back to back."""
    xs = [np.zeros((batch, net.n_in), np.float32) for net in (models.generator, models.locomotion)]
    out = []
    for _ in range(calls):
        t = time.perf_counter()
        while time.perf_counter() - t < wait_ms / 1e3:
            pass
        t = time.perf_counter()
        models.generator.run(xs[0])
        models.locomotion.run(xs[1])
        out.append((time.perf_counter() - t) * 1e3)
    return out


# The baseline checkout's matches, stepped in a process of its own block by block between this code's blocks (the same
# seeds, the same AI against AI, the same steps from the start): only the step's public names, which older checkouts
# have too. Replies start with a marker, so that anything else the old code prints is skipped.
_MARK = "@fightdemo-bench "
_MATCH_WORKER = """
import json, sys, time
from fightdemo.game.fighter import start_fighters
from fightdemo.game.models import load_models
from fightdemo.game.sim import step_groups
from fightdemo.input.command import Command
models, ai, groups = load_models(sys.argv[1] or None), [Command(ai=True), Command(ai=True)], {}
print(MARK + "ready", flush=True)
for line in sys.stdin:
    m, k = map(int, line.split())
    g, ts = groups.get(m) or [start_fighters(models, 2, seed) for seed in range(m)], []
    for _ in range(k):
        t, c = time.perf_counter(), time.process_time()
        g, _ = step_groups(g, [ai] * m, models)
        ts.append(((time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3))
    groups[m] = g
    print(MARK + json.dumps(ts), flush=True)
""".replace("MARK", repr(_MARK))
WORKER_TIMEOUT = 300.0  # s to wait for one reply of the baseline's worker (loading its models, one block of steps)


class _BaselineMatches:
    """The baseline checkout's matches in a subprocess on ``models`` (a folder; None: the shipped set): :meth:`steps`
    runs ``k`` steps of ``m`` matches there and gives their wall and CPU times (ms). A worker that dies, hangs past
    :data:`WORKER_TIMEOUT` or cannot load the step raises ValueError with the tail of what it printed."""

    def __init__(self, path: Path, models: str | Path | None = None) -> None:
        self.path, self.log = path, tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _MATCH_WORKER, str(models or "")],
            cwd=path,
            env={**os.environ, "PYTHONPATH": str(path)},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.log,
            text=True,
        )
        try:
            self._reply()
        except ValueError:
            self.close()
            raise

    def _reply(self) -> str:
        """The worker's next marked line (without the marker)."""
        with selectors.DefaultSelector() as sel:
            sel.register(self.proc.stdout, selectors.EVENT_READ)
            deadline = time.monotonic() + WORKER_TIMEOUT
            while True:
                if not sel.select(max(0.0, deadline - time.monotonic())):
                    self.proc.kill()
                    raise ValueError(f"{self.path}: its matches gave no answer in {WORKER_TIMEOUT:.0f} s")
                line = self.proc.stdout.readline()
                if not line:
                    self.proc.wait()
                    self.log.seek(0)
                    tail = self.log.read().strip().splitlines()[-1:] or [f"exit status {self.proc.returncode}"]
                    raise ValueError(f"{self.path}: its matches stopped ({tail[0][:200]})")
                if line.startswith(_MARK):
                    return line[len(_MARK) :]

    def steps(self, m: int, k: int) -> list[tuple[float, float]]:
        try:
            self.proc.stdin.write(f"{m} {k}\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass  # it died: _reply says why
        return [tuple(t) for t in json.loads(self._reply())]

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except BrokenPipeError:
                pass
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def _baseline_round(path: Path) -> dict:
    """One round of the baseline checkout's own simulation benchmark, its step alone (no matches, no start-up, where
    its bench has those options): its JSON rows by fighter count (``fighters``)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        env = {**os.environ, "PYTHONPATH": str(path)}
        cmd = [sys.executable, "-m", "fightdemo.cli", "bench", "--only", "sim", "--sim-rounds", "1", "--json", str(out)]
        done = subprocess.run(cmd + ["--sim-matches", "--no-sim-startup"], cwd=path, env=env, capture_output=True)
        if done.returncode == 2:  # an older bench without those options
            done = subprocess.run(cmd, cwd=path, env=env, capture_output=True)
        if done.returncode != 0 or not out.is_file():
            tail = (done.stderr or done.stdout).decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
            raise ValueError(f"{path}: its `fightdemo bench --only sim` failed ({tail[0][:200]})")
        return {"fighters": {r["fighters"]: r for r in json.loads(out.read_text())["simulation"]}}


def bench_sims(
    models: Models,
    counts: tuple[int, ...] = (1, 2),
    rounds: int = 4,
    frames: int = 150,
    warmup: int = 30,
    matches: tuple[int, ...] = MATCHES,
    match_frames: int = 45,
    baseline: str | Path | None = None,
    models_folder: str | Path | None = None,
) -> dict:
    """The step for each fighter count and for each number of matches, timed in ``rounds`` alternating blocks.

    This machine's speed moves with what else its host runs, by up to 2x within seconds; alternating the rows
    block by block lets every figure see the same spells. Per fighter count: the step (wall and CPU time), the
    same steps again with both networks' outputs replayed from the timed block instead of computed (the motion is
    the same: the step is deterministic), which splits the step into its network calls as they cost inside the loop
    and the rest, and the two network calls alone, back to back. Per number of matches (AI against AI): the step of
    all matches together and the network calls alone at their batch. Returns ``{"fighters": rows, "matches": rows,
    "baseline": rows or None}``.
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
            "replayed_cpu": [],
            "calls_cpu": [],
            "after": [],
            "waits": [],
        }
        for n in counts
    }
    mruns = {
        m: {"groups": [start_fighters(models, 2, seed) for seed in range(m)], "totals": [], "cpu": []} for m in matches
    }
    from fightdemo.game.rollback import new_game
    from fightdemo.game.rules import load_rules

    rb = {"state": new_game(models, load_rules()), "snaps": [], "save": [], "load": [], "capture": [], "step": []}
    rb["rollback"] = []
    rb["same"], loads = True, [_load()]
    base_rounds: list[dict] = []
    base_matches, base_note = None, None
    if baseline is not None and matches:
        try:
            base_matches = _BaselineMatches(Path(baseline), models_folder)
        except ValueError as e:  # e.g. a checkout from before step_groups: its step rows still come
            base_note = str(e)
    bruns = {m: {"totals": [], "cpu": []} for m in matches}
    ai = [Command(ai=True), Command(ai=True)]
    try:
        for rnd in range(rounds):
            if rnd:
                loads.append(_load())
            for n, r in runs.items():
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
                    t, c = time.perf_counter(), time.process_time()
                    r["replay_fs"], _ = step(r["replay_fs"], _commands(r["frame"] + i, n), replaying)
                    if rnd > 0 or i >= warmup:
                        r["replayed"].append((time.perf_counter() - t) * 1e3)
                        r["replayed_cpu"].append((time.process_time() - c) * 1e3)
                r["frame"] += steps
                c = time.process_time()
                g, lo = _calls_alone(models, n, frames // 3)
                r["calls_cpu"].append((time.process_time() - c) * 1e3 / (frames // 3))
                r["gen"] += g
                r["loco"] += lo
                r["waits"].append(float(np.median(r["replayed"])))  # the step's time without its calls so far
                r["after"] += _calls_after_wait(models, n, frames // 3, r["waits"][-1])
            for m, r in mruns.items():
                steps = match_frames + (warmup // 3 if rnd == 0 else 0)
                for i in range(steps):
                    t, c = time.perf_counter(), time.process_time()
                    r["groups"], _ = step_groups(r["groups"], [ai] * m, models)
                    if rnd > 0 or i >= warmup // 3:
                        r["totals"].append((time.perf_counter() - t) * 1e3)
                        r["cpu"].append((time.process_time() - c) * 1e3)
                g, lo = _calls_alone(models, 2 * m, match_frames // 3)
                r.setdefault("gen", []).extend(g)
                r.setdefault("loco", []).extend(lo)
                if base_matches is not None:  # the same steps of the same matches in the baseline's code, right after
                    times = base_matches.steps(m, steps)[(warmup // 3 if rnd == 0 else 0) :]
                    bruns[m]["totals"] += [t for t, _ in times]
                    bruns[m]["cpu"] += [c for _, c in times]
                    bruns[m]["gen"], bruns[m]["loco"] = r["gen"], r["loco"]
            _rollback_round(models, rb, match_frames + (warmup if rnd == 0 else 0))
            if baseline is not None:
                base_rounds.append(_baseline_round(Path(baseline)))
    finally:
        if base_matches is not None:
            base_matches.close()
    loads.append(_load())
    host = {"load_before": loads[0], "load_after": loads[-1], "load_max": max(loads), "busy": max(loads) > BUSY_LOAD}
    threads = {
        name: getattr(models, name).thread_report()
        for name in ("generator", "locomotion")
        if hasattr(getattr(models, name), "thread_report")
    }
    return {
        "threads": threads,
        "fighters": [_fighter_row(n, r, rounds) | host for n, r in runs.items()],
        "matches": [row | host for row in _match_rows(mruns, rounds)],
        "rollback": _rollback_row(rb) | host,
        "host": host | {"loads": loads},
        "baseline": _baseline_rows(base_rounds, Path(baseline)) if baseline is not None else None,
        "baseline_matches": (
            [row | {"code": _rev(Path(baseline))} for row in _match_rows(bruns, rounds)] if base_matches else None
        ),
        "baseline_matches_note": base_note,
    }


def _rollback_row(r: dict) -> dict:
    step_ms = float(np.median(r["step"]))
    rb = float(np.median(r["rollback"]))
    return {
        "frames_back": ROLLBACK_FRAMES,
        "snapshot_bytes": r["bytes"],
        "save_median_ms": float(np.median(r["save"])),
        "load_median_ms": float(np.median(r["load"])),
        "capture_median_ms": float(np.median(r["capture"])),
        "step_median_ms": step_ms,
        "rollback_median_ms": rb,
        "rollback_p95_ms": float(np.percentile(r["rollback"], 95)),
        "rollback_over_steps": rb / (ROLLBACK_FRAMES * step_ms),
        "rollbacks": len(r["rollback"]),
        "same_state": r["same"],
    }


def _fighter_row(n: int, r: dict, rounds: int) -> dict:
    step_ms, rest_ms = float(np.median(r["totals"])), float(np.median(r["replayed"]))
    gen_ms, loco_ms = float(np.median(r["gen"])), float(np.median(r["loco"]))
    cpu_ms = float(np.median(r["cpu"]))
    calls = gen_ms + loco_ms
    return {
        "fighters": n,
        "step_median_ms": step_ms,
        "step_p95_ms": float(np.percentile(r["totals"], 95)),
        "step_cpu_median_ms": cpu_ms,
        "steps": len(r["totals"]),
        "rounds": rounds,
        "stages_median_ms": {s: float(np.median(v)) for s, v in r["stages"].items()},
        "generator_alone_ms": gen_ms,
        "locomotion_alone_ms": loco_ms,
        "calls_alone_ms": calls,
        "without_networks_ms": rest_ms,
        "networks_in_loop_ms": step_ms - rest_ms,
        "replay_same_motion": all(
            np.array_equal(a.character.positions, b.character.positions)
            for a, b in zip(r["fs"], r["replay_fs"], strict=True)
        ),
        "step_over_calls": step_ms / calls,
        "inside_over_alone": (step_ms - rest_ms) / calls,
        "cpu_over_wall": cpu_ms / step_ms,
        # CPU time alone, where a busy host leaves this process less than a core (wall time then waits for it)
        "without_networks_cpu_ms": float(np.median(r["replayed_cpu"])),
        "calls_alone_cpu_ms": float(np.median(r["calls_cpu"])),
        "cpu_step_over_calls": cpu_ms / float(np.median(r["calls_cpu"])),
        # the generator call as the step times it (its stage), against the same call alone: the same calls, one block
        "generator_inside_over_alone": float(np.median(r["stages"]["inference"])) / gen_ms,
        # the calls after as long a busy-wait as the step's own time without them: the host's part of "inside"
        "wait_ms": float(np.median(r["waits"])),
        "calls_after_wait_ms": float(np.median(r["after"])),
        "after_wait_over_alone": float(np.median(r["after"])) / calls,
    }


def _match_rows(mruns: dict, rounds: int) -> list[dict]:
    rows = []
    for m, r in mruns.items():
        step_ms = float(np.median(r["totals"]))
        calls = float(np.median(r["gen"])) + float(np.median(r["loco"]))
        rows.append(
            {
                "matches": m,
                "fighters": 2 * m,
                "steps": len(r["totals"]),
                "rounds": rounds,
                "step_median_ms": step_ms,
                "step_p95_ms": float(np.percentile(r["totals"], 95)),
                "step_cpu_median_ms": float(np.median(r["cpu"])),
                "calls_alone_ms": calls,
                "ms_per_match": step_ms / m,
                "real_time": step_ms <= DT * 1e3,
            }
        )
    for row in rows[1:]:
        one = rows[0]  # each added match against its share of the batched network calls
        added = (row["step_median_ms"] - one["step_median_ms"]) / (row["matches"] - one["matches"])
        share = row["calls_alone_ms"] / row["matches"]
        row |= {"added_match_ms": added, "network_share_ms": share, "added_match_over_share": added / share}
    return rows


def _rev(path: Path) -> str:
    """The checkout's short commit (its folder's name where git cannot say)."""
    try:
        return subprocess.run(
            ["git", "-C", str(path), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return path.name


def _baseline_rows(rounds: list[dict], path: Path) -> list[dict]:
    """The baseline's rows: per fighter count the median over its rounds of each round's figures."""
    rev = _rev(path)
    rows = []
    for n in rounds[0]["fighters"]:
        rs = [r["fighters"][n] for r in rounds]
        keys = ("step_median_ms", "step_p95_ms", "step_cpu_median_ms", "generator_alone_ms", "locomotion_alone_ms")
        med = {k: float(np.median([r[k] for r in rs])) for k in keys + ("without_networks_ms",)}
        calls = med["generator_alone_ms"] + med["locomotion_alone_ms"]
        step_ms, rest_ms = med["step_median_ms"], med["without_networks_ms"]
        rows.append(
            med
            | {
                "fighters": n,
                "code": rev,
                "steps": sum(r["steps"] for r in rs),
                "calls_alone_ms": calls,
                "networks_in_loop_ms": step_ms - rest_ms,
                "step_over_calls": step_ms / calls,
                "inside_over_alone": (step_ms - rest_ms) / calls,
                "cpu_over_wall": med["step_cpu_median_ms"] / step_ms,
            }
        )
    return rows


def _mark(value: float, goal: float) -> str:
    return f"{value:.2f}x" + ("" if value <= goal else "!")


def format_sim(result: dict) -> str:
    """The step table (this code, and the baseline under it when timed), the stages, and the matches table; a ratio
    over its goal is marked with !."""
    rows, base = result["fighters"], result.get("baseline") or []
    head = (
        f"  {'fighters':>8} {'code':>8} {'step ms':>8} {'p95 ms':>7} {'calls alone':>11} {'step/calls':>10} "
        f"{'calls inside':>12} {'inside/alone':>12} {'no networks':>11} {'cpu ms':>7} {'cpu/wall':>8}"
    )
    lines = [
        f"simulation step (shipped models; {rows[0]['steps']} steps per row in {rows[0]['rounds']} alternating rounds; "
        f"goals: step/calls <= {GOALS['step_over_calls']}x, inside/alone <= {GOALS['inside_over_alone']}x, "
        f"cpu/wall <= {GOALS['cpu_over_wall']}x)",
        head,
    ]
    for r in rows + base:
        lines.append(
            f"  {r['fighters']:>8} {r.get('code', 'this'):>8} {r['step_median_ms']:>8.2f} "
            f"{r['step_p95_ms']:>7.2f} {r['calls_alone_ms']:>11.2f} "
            f"{_mark(r['step_over_calls'], GOALS['step_over_calls']):>10} {r['networks_in_loop_ms']:>12.2f} "
            f"{_mark(r['inside_over_alone'], GOALS['inside_over_alone']):>12} {r['without_networks_ms']:>11.2f} "
            f"{r['step_cpu_median_ms']:>7.2f} {_mark(r['cpu_over_wall'], GOALS['cpu_over_wall']):>8}"
        )
    lines.append(
        "  calls alone: generator + locomotion network back to back at the step's batch; calls inside: the step less "
        "the same steps with both networks' outputs replayed (no networks)"
    )
    for r in rows:
        lines.append(
            f"  {r['fighters']} fighter{'s' if r['fighters'] > 1 else ''}, CPU time (what a busy host's waits leave "
            f"out): step {r['step_cpu_median_ms']:.2f} ms, no networks {r['without_networks_cpu_ms']:.2f} ms, calls "
            f"alone {r['calls_alone_cpu_ms']:.2f} ms, step/calls {r['cpu_step_over_calls']:.2f}x; the generator call "
            f"inside the step (its stage) {r['stages_median_ms']['inference']:.2f} ms, "
            f"{r['generator_inside_over_alone']:.2f}x the call alone"
        )
    for r in rows:
        if "calls_after_wait_ms" in r:
            lines.append(
                f"  {r['fighters']} fighter{'s' if r['fighters'] > 1 else ''}, the calls after {r['wait_ms']:.2f} ms "
                f"of busy-waiting (the step's time without them, none of its work): {r['calls_after_wait_ms']:.2f} ms, "
                f"{r['after_wait_over_alone']:.2f}x back to back (calls inside: "
                f"{r['networks_in_loop_ms'] / r['calls_alone_ms']:.2f}x)"
            )
    for r in rows:
        st = " ".join(f"{k} {v:.2f}" for k, v in r["stages_median_ms"].items())
        lines.append(f"  {r['fighters']} fighter{'s' if r['fighters'] > 1 else ''}, stage medians (ms): {st}")
        if not r["replay_same_motion"]:
            lines.append("  WARNING: the replayed motion differs, so the split into network calls and the rest is void")
    for name, report in (result.get("threads") or {}).items():
        for batch, by in sorted(report.items()):
            if len(by) < 2:
                continue
            best = min(by, key=lambda t: by[t]["wall_ms"])
            parts = [
                f"{t} thread{'s' if t > 1 else ''} {v['wall_ms']:.2f} ms ({v['cpu_ms']:.2f} CPU)" for t, v in by.items()
            ]
            lines.append(f"  {name} at batch {batch} (last calls): {', '.join(parts)}: runs on {best}")
    rb = result.get("rollback")
    if rb:
        lines.append(
            f"rollback (a 2-fighter match, AI against AI, {rb['rollbacks']} times): restore the capture "
            f"{rb['frames_back']} frames back and re-simulate them {rb['rollback_median_ms']:.2f} ms median, "
            f"{rb['rollback_p95_ms']:.2f} p95 ({rb['rollback_over_steps']:.2f}x {rb['frames_back']} steps of "
            f"{rb['step_median_ms']:.2f}); a capture {rb['capture_median_ms']:.3f} ms; as bytes (checksums, files): "
            f"{rb['snapshot_bytes']:,} bytes, save {rb['save_median_ms']:.2f} ms, load {rb['load_median_ms']:.2f} ms"
            + ("" if rb["same_state"] else "; WARNING: re-simulated state differs")
        )
    host = result.get("host")
    if host:
        lines.append(
            f"host load average {host['load_before']:.2f} before, {host['load_after']:.2f} after, at most "
            f"{host['load_max']:.2f}"
            + (f": BUSY (above {BUSY_LOAD}), timings not to be trusted" if host["busy"] else "")
        )
    ms = result.get("matches") or []
    if ms:
        lines += [
            f"matches stepped together (AI against AI; {ms[0]['steps']} steps per row; goals: 16 matches within "
            f"{DT * 1e3:.1f} ms, an added match <= {GOALS['added_match_over_share']}x its share of the network calls)",
            f"  {'matches':>8} {'fighters':>8} {'code':>8} {'step ms':>8} {'p95 ms':>7} {'cpu ms':>7} "
            f"{'calls alone':>11} {'per match':>9} {'added match':>11} {'its share':>9} {'added/share':>11}",
        ]
        for r in ms + (result.get("baseline_matches") or []):
            extra = (
                f"{r['added_match_ms']:>11.2f} {r['network_share_ms']:>9.2f} "
                f"{_mark(r['added_match_over_share'], GOALS['added_match_over_share']):>11}"
                if "added_match_ms" in r
                else f"{'':>11} {'':>9} {'':>11}"
            )
            lines.append(
                f"  {r['matches']:>8} {r['fighters']:>8} {r.get('code', 'this'):>8} {r['step_median_ms']:>8.2f} "
                f"{r['step_p95_ms']:>7.2f} "
                f"{r['step_cpu_median_ms']:>7.2f} {r['calls_alone_ms']:>11.2f} {r['ms_per_match']:>9.2f} {extra}"
                + ("" if r["real_time"] else "  slower than real time")
            )
        if result.get("baseline_matches_note"):
            lines.append(f"  the baseline's matches were not timed: {result['baseline_matches_note']}")
        if result.get("baseline_matches"):
            lines.append(
                "  the baseline's rows: its code stepping the same matches in a process of its own, block by block "
                "between this code's (the same steps from the start); calls alone are this code's (the same networks)"
            )
    return "\n".join(lines)
