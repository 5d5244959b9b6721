"""Start-up benchmark: how long a fresh process takes to reach its first simulation step.

``fightdemo run --script assets/scripts/showcase.toml --frames 1`` is timed as a whole (interpreter, imports, the
models and clip database, the compiled kernels, one step, the summary): an upper bound of the time to the first
step. Warm: numba's compile cache as the last run left it. First start: an empty cache folder (``NUMBA_CACHE_DIR``),
as after a fresh install: the shipped compiled kernels are copied in and loaded (:mod:`fightdemo.kernels.shipped`).
Cold: an empty cache folder without the shipped kernels (``FIGHTDEMO_NO_SHIPPED_KERNELS``: another numba or Python),
so every kernel compiles first.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

from fightdemo import resources

SHOWCASE = resources.script_path("showcase")
GOAL_S = 1.5  # the warm start
FIRST_GOAL_S = 5.0  # the first start after a fresh install


def _cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def _time_run(env: dict) -> tuple[float, float]:
    """Wall and CPU seconds of one process (CPU: what it costs where no other process takes the cores)."""
    cmd = [sys.executable, "-m", "fightdemo.cli", "run", "--script", str(SHOWCASE), "--frames", "1", "--no-replay"]
    t, c = time.perf_counter(), _cpu()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        raise ValueError(f"`fightdemo run --frames 1` failed while timing the start-up ({tail[0][:200]})")
    return time.perf_counter() - t, _cpu() - c


def bench_startup(warm_runs: int = 3) -> dict:
    """Seconds to the first step: the median of ``warm_runs`` warm starts, and one cold start (kernels compiled)."""
    env = {**os.environ, "PYTHONPATH": str(resources.REPO)}  # the child runs this copy of the package
    _time_run(env)  # fills the cache if it is empty, and the page cache
    warm = sorted(_time_run(env) for _ in range(warm_runs))
    with tempfile.TemporaryDirectory() as cache:
        first, first_cpu = _time_run({**env, "NUMBA_CACHE_DIR": cache})
    with tempfile.TemporaryDirectory() as cache:
        cold, cold_cpu = _time_run({**env, "NUMBA_CACHE_DIR": cache, "FIGHTDEMO_NO_SHIPPED_KERNELS": "1"})
    mid = warm[len(warm) // 2]
    return {
        "warm_s": mid[0],
        "warm_cpu_s": mid[1],
        "warm_runs_s": [w for w, _ in warm],
        "first_s": first,
        "first_cpu_s": first_cpu,
        "cold_s": cold,
        "cold_cpu_s": cold_cpu,
        "goal_s": GOAL_S,
        "first_goal_s": FIRST_GOAL_S,
    }


def format_startup(r: dict) -> str:
    """The start-up line (a saved run from before the shipped kernels has no first start)."""
    ok = "within" if r["warm_s"] <= r["goal_s"] else "OVER"
    first = ""
    if "first_s" in r:
        fok = "within" if r["first_s"] <= r["first_goal_s"] else "OVER"
        first = (
            f", first start after an install {r['first_s']:.2f} s (the shipped compiled kernels; {fok} the "
            f"{r['first_goal_s']:g} s goal; CPU {r['first_cpu_s']:.2f} s)"
        )
    return (
        f"start-up to the first step (`fightdemo run --script showcase.toml --frames 1`, whole process): warm "
        f"{r['warm_s']:.2f} s (median of {', '.join(f'{t:.2f}' for t in r['warm_runs_s'])}; {ok} the "
        f"{r['goal_s']:g} s goal; CPU {r['warm_cpu_s']:.2f} s){first}, cold {r['cold_s']:.2f} s (CPU "
        f"{r['cold_cpu_s']:.2f} s: numba compiling every kernel, as where the shipped ones do not fit)"
    )
