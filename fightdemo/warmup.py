"""The first start on a new machine: the step's numba kernels loaded from the compiled copies the package ships, or
else compiled in parallel with a line saying so.

numba compiles a kernel at its first call and caches it on disk (:mod:`fightdemo.kernels`); the first step of a
fresh install used to compile all of them one after the other, silently (17-30 s; about 10 s to the first step on
two cores with LLVM's optimisation level 1 and two processes). The kernels are compiled for numba's ``generic`` CPU
(portable x86-64 code, the same bits as the host's own: :mod:`fightdemo.kernels`), so the package can ship them:
``kernels/compiled.zip`` holds numba's cache files of every kernel, for one numba, Python and machine, written by
``python -m fightdemo.warmup --ship`` (a test checks that it matches the kernels' source). :func:`precompile` copies
them into numba's cache folder where they fit; where they do not (another numba or Python, changed kernels, a user's
own NUMBA_CPU_NAME) it compiles the kernels ahead of the first step, split over one process per core, from the
argument types recorded in ``kernel_signatures.json`` (``--record`` writes it; a test checks it against a real step),
with one line while it works. Either way it leaves a marker in the cache folder so later starts skip it. Anything that
goes wrong leaves the kernels to compile at their first call: slower, never different.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

SIGNATURES = Path(__file__).with_name("kernel_signatures.json")


def _kernels():
    from fightdemo import kernels

    return kernels


def _kernel(name: str):
    """The dispatcher of ``"module.function"`` in :mod:`fightdemo.kernels`."""
    module, function = name.split(".")
    return getattr(getattr(_kernels(), module), function)


def entry_points() -> list[str]:
    """The kernels the step calls, as ``"module.function"`` (numba dispatchers of the :mod:`fightdemo.kernels` stage
    modules, without a leading underscore)."""
    k = _kernels()
    return sorted(
        f"{m}.{n}"
        for m in k.MODULES
        for n, v in vars(getattr(k, m)).items()
        if not n.startswith("_") and hasattr(v, "signatures") and v.__module__ == f"fightdemo.kernels.{m}"
    )


def record() -> dict[str, list[str]]:
    """Run a few steps of two fighters (every kernel) and the signatures each kernel was compiled for."""
    import numpy as np

    from fightdemo.game.fighter import start_fighters
    from fightdemo.game.matching import bend_path
    from fightdemo.game.models import load_models
    from fightdemo.game.sim import step
    from fightdemo.input.command import Command
    from fightdemo.layering import N_CHANNELS, Layer, mix

    models = load_models(threads=1, warm=False)
    fs = start_fighters(models, 2, 0)
    for i in range(150):  # walking in, strikes, the AI's avoidance: every kernel of the step runs
        fs, info = step(fs, [Command(move=(0.0, 0.6), punch=i % 40 == 5, kick=i % 40 == 25), Command(ai=True)], models)
    one = start_fighters(models, 1, 0)
    for i in range(40):  # a fighter alone (a batch of one: views where two fighters' arrays are stacked)
        one, _ = step(one, [Command(move=(0.0, 0.6), punch=i % 20 == 5)], models)
    # the Python mix's ramp (what a fighter with an additive-mode layer takes instead of the compiled mix): blend_keys
    s = info.mixed[0]
    mix([Layer("a", s, 1.0, np.zeros(N_CHANNELS)), Layer("b", s, 0.5, np.ones(N_CHANNELS))])
    bend_path(*models.clips.future(0, 0), 0.5)  # a hit reaction's path bent the way it was hit: bend_series
    sigs = {n: [repr(s) for s in _kernel(n).signatures] for n in entry_points() if hasattr(_kernel(n), "compile")}
    return {n: v for n, v in sigs.items() if v}


def _signature(text: str):
    from numba.core import types

    env = {"Array": types.Array, "float64": types.float64, "int64": types.int64, "bool": types.boolean}
    return tuple(eval(text, {"__builtins__": {}}, env))  # noqa: S307 - our own file, numba type names only


def compile_share(part: int, parts: int) -> None:
    """Compile every ``parts``-th kernel from ``part`` on (one worker's share) into numba's disk cache."""
    sigs = json.loads(SIGNATURES.read_text())
    for i, name in enumerate(sorted(sigs)):
        if i % parts == part:
            for s in sigs[name]:
                _kernel(name).compile(_signature(s))


def _marker() -> Path | None:
    """Where the marker of a finished precompile goes: numba's cache folder of the kernels, with a key of the kernels'
    source, numba's version and this CPU (any of them changed: numba recompiles, so do we)."""
    try:
        import numba

        k = _kernels()
        import llvmlite.binding as llvm

        folder = Path(k.locomotion.pull_root._cache._cache_path)
        cpu = numba.config.CPU_NAME or llvm.get_host_cpu_name()
    except Exception:  # a numba without these internals: no marker, the kernels compile at first call
        return None
    key = hashlib.blake2b(k.shipped.sources_key().encode(), digest_size=8)
    key.update(f"{numba.__version__} {cpu} {sys.version_info[:2]}".encode())
    return folder / f"fightdemo-warm-{key.hexdigest()}"


def load_cached() -> bool:
    """Every recorded kernel signature loaded into its dispatcher from numba's cache, compiling nothing; whether all
    of them were there (else none is compiled here, and the caller compiles them)."""
    sigs = {name: [_signature(t) for t in texts] for name, texts in json.loads(SIGNATURES.read_text()).items()}
    try:
        for name, types in sigs.items():
            d = _kernel(name)
            if any(d._cache.load_overload(t, d.targetctx) is None for t in types):
                return False
        for name, types in sigs.items():  # all there: into the dispatchers (each loads its own again, from disk)
            for t in types:
                _kernel(name).compile(t)
    except Exception:  # a damaged cache file, numba's internals moved: compile them
        return False
    return not any(_kernel(name).stats.cache_misses for name in sigs)


def pending() -> bool:
    """Whether this start will compile the kernels (a new machine, new kernels or a new numba, where the shipped
    compiled kernels do not fit)."""
    marker = _marker()
    return marker is not None and not marker.exists() and SIGNATURES.is_file() and not _kernels().SEEDED


def precompile(log=None, jobs: int | None = None) -> float:
    """Compile the kernels in ``jobs`` processes (default: one per core, at most 4) unless a previous start did;
    returns the seconds it took (0.0 when they were cached)."""
    marker = _marker()
    if marker is None or marker.exists() or not SIGNATURES.is_file():
        return 0.0
    t = time.perf_counter()
    if _kernels().SEEDED and load_cached():
        _mark(marker, f"loaded the shipped kernels in {time.perf_counter() - t:.2f} s")
        return 0.0
    jobs = jobs or default_jobs()
    say = log if log is not None else lambda m: print(m, file=sys.stderr, flush=True)
    how = "" if jobs == 1 else f" in {jobs} processes"
    say(f"fightdemo: first start on this machine: compiling the simulation for this CPU{how} (once, about 10 s on "
        f"two cores; cached in {marker.parent})")  # fmt: skip
    t = time.perf_counter()
    if jobs == 1:
        try:
            compile_share(0, 1)
            ok = True
        except Exception:  # a type numba no longer takes: those kernels compile at their first call instead
            ok = False
        return _done(marker, ok, time.perf_counter() - t, say)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(Path(__file__).parent.parent),
                                                                      os.environ.get("PYTHONPATH")]))}  # fmt: skip
    procs = [
        subprocess.Popen([sys.executable, "-m", "fightdemo.warmup", "--compile", f"{p}/{jobs}"], env=env)
        for p in range(jobs)
    ]
    ok = all([p.wait() == 0 for p in procs])
    return _done(marker, ok, time.perf_counter() - t, say)


def default_jobs() -> int:
    """Worker processes for the precompile: one per core, at most 4. Measured on this project's 2-vCPU host (AMD
    EPYC, an empty cache): one process compiled in 17 s (19.1 s to the first step), two in 15 s (16.7 s; 27 s of
    CPU, as each process pays numba's start-up and compiles the kernels' shared helpers again)."""
    return max(1, min(4, os.cpu_count() or 1))


def _done(marker: Path, ok: bool, seconds: float, say) -> float:
    say(
        f"fightdemo: compiled in {seconds:.0f} s"
        if ok
        else "fightdemo: precompiling failed; the kernels compile as used"
    )
    # either way not again: what a worker left undone compiles at its first call, and numba caches that too
    _mark(marker, f"{'compiled' if ok else 'failed'} in {seconds:.1f} s")
    return seconds


def _mark(marker: Path, text: str) -> None:
    """Leave the marker that later starts skip the precompile by (a read-only cache: they check again)."""
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(text + "\n")
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m fightdemo.warmup", description=__doc__.splitlines()[0])
    p.add_argument("--record", action="store_true", help=f"write {SIGNATURES.name} from a real step")
    p.add_argument("--out", type=Path, default=SIGNATURES, help="with --record: write here instead")
    p.add_argument("--ship", action="store_true", help="compile every kernel afresh into kernels/compiled.zip")
    p.add_argument("--compile", metavar="I/N", help="compile share I of N of the kernels (a precompile worker)")
    args = p.parse_args(argv)
    if args.record:
        import tempfile

        # an empty cache: every kernel compiles here, the ones only other kernels call too, so the record does not
        # depend on what an earlier run left cached (numba must not be imported yet)
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="fightdemo-record-")
        os.environ["FIGHTDEMO_NO_SHIPPED_KERNELS"] = "1"
        args.out.write_text(json.dumps(record(), indent=1) + "\n")
        print(f"wrote {args.out}")
    elif args.ship:
        from fightdemo.kernels import shipped

        made = shipped.ship()
        print(f"wrote {shipped.ARCHIVE} ({shipped.ARCHIVE.stat().st_size / 1e3:.0f} kB) for {json.dumps(made)}")
    elif args.compile:
        i, n = (int(v) for v in args.compile.split("/"))
        compile_share(i, n)
    else:
        print(f"precompiled in {precompile():.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
