"""``fightdemo bench`` generator section: inference latency (onnxruntime vs torch eager) and training throughput.

Timings are printed as a table with ratios against the torch baseline measured in the same run;
``--json PATH`` also writes them. Never used as a timed assertion in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

BUDGET_MS = 1.5  # DESIGN.md: generator for two fighters at paper size, median, onnxruntime


def add_bench_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("generator benchmark")
    g.add_argument(
        "--model",
        help="exported generator .onnx to time (default: a randomly initialised MoE of --experts/--hidden, "
        "exported to a temporary folder)",
    )
    g.add_argument("--experts", type=int, default=8, help="experts K of the random model (default 8, paper size)")
    g.add_argument(
        "--hidden", type=int, default=512, help="hidden width H of the random model (default 512, paper size)"
    )
    g.add_argument("--threads", type=int, default=2, help="intra-op threads for onnxruntime and torch (default 2)")
    g.add_argument("--iters", type=int, default=1000, help="timed calls per latency measurement (default 1000)")
    g.add_argument(
        "--train-steps",
        type=int,
        default=200,
        help="optimiser steps timed for training throughput, 0 skips (default 200)",
    )
    g.add_argument(
        "--train-batch", type=int, default=256, help="batch size of the training throughput test (default 256)"
    )
    g.add_argument(
        "--data", help="dataset folder to time batch reading from (default: a temporary memmap of random rows)"
    )
    g.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    o = parser.add_argument_group("other sections")
    o.add_argument(
        "--sim",
        action="store_true",
        help="also time the whole simulation step for 1 and 2 fighters on the shipped models "
        "(--models), against the generator and locomotion calls alone, and again with both "
        "networks' outputs replayed (the step without its network calls), and 1, 4, 16 matches stepped together",
    )
    o.add_argument("--models", help="models folder for --sim (default: models/)")
    o.add_argument(
        "--sim-rounds",
        type=int,
        default=4,
        help="alternating rounds for --sim: 150 steps per fighter count and 45 per number of matches (default 4)",
    )
    o.add_argument(
        "--sim-matches",
        type=int,
        nargs="*",
        default=[1, 4, 16, 64],  # bench_sim.MATCHES (not imported here: it loads the game)
        metavar="N",
        help="numbers of AI-vs-AI matches --sim steps together, first the one the others are compared with; none "
        "skips the matches table (default 1 4 16 64)",
    )
    o.add_argument(
        "--no-sim-startup",
        dest="sim_startup",
        action="store_false",
        help="skip --sim's start-up timing (by default it times fresh `fightdemo run --frames 1` processes, warm and "
        "with an empty numba cache)",
    )
    o.add_argument(
        "--sim-baseline",
        metavar="DIR",
        help="an older checkout to time in the same run (e.g. `git worktree add /tmp/base 6fe3ebc`): one round of "
        "its own `fightdemo bench --only sim` between this code's rounds, its rows printed under this code's",
    )
    o.add_argument(
        "--render", action="store_true", help="also time rendering two skinned fighters at 1280x720 offscreen (EGL)"
    )
    o.add_argument("--only", choices=["sim", "render"], help="run only this section (skip the generator benchmark)")
    o.add_argument(
        "--show",
        metavar="JSON",
        help="print the simulation tables of an earlier run's --json file instead of measuring (docs/performance.md "
        "is written from these, never typed)",
    )


def _stats(ts: list[float]) -> dict:
    a = np.asarray(ts) * 1e3
    return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)), "mean_ms": float(a.mean())}


def _time_pair(fa, fb, iters: int, rounds: int = 5, warmup: int = 50) -> tuple[dict, dict]:
    """Time two callables in alternating blocks, so load changes on a shared machine hit both alike."""
    ta, tb = [], []
    for f in (fa, fb):
        for _ in range(warmup):
            f()
    for _ in range(rounds):
        for f, ts in ((fa, ta), (fb, tb)):
            for _ in range(max(1, iters // rounds)):
                t0 = time.perf_counter()
                f()
                ts.append(time.perf_counter() - t0)
    return _stats(ta), _stats(tb)


def _random_generator(kind: str, experts: int, hidden: int, seed: int = 0):
    import torch

    from fightdemo.layout import GENERATOR_INPUT, GENERATOR_OUTPUT
    from fightdemo.nets.generator import Generator
    from fightdemo.nets.train import TrainConfig, net_config

    torch.manual_seed(seed)
    cfg = TrainConfig(data="", out="", model=kind, experts=experts, hidden=hidden)
    nin, nout = GENERATOR_INPUT.size, GENERATOR_OUTPUT.size
    return Generator(kind, net_config(cfg), np.zeros(nin), np.ones(nin), np.zeros(nout), np.ones(nout))


def bench_latency(model: str | None, experts: int, hidden: int, threads: int, iters: int) -> dict:
    """Median/p95 per call at batch 1 and 2 in onnxruntime and torch eager (same model sizes)."""
    import torch

    from fightdemo.nets.export import export_onnx, sidecar
    from fightdemo.nets.runtime import GeneratorRuntime

    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        if model:
            rt = GeneratorRuntime(model, threads)
            m = rt.meta["model"]
            kind, experts, hidden = m["kind"], m.get("experts", experts), m["hidden"]
            gen = _random_generator(kind, experts, hidden)
        else:
            kind = "moe"
            gen = _random_generator(kind, experts, hidden).eval()
            path = export_onnx(gen, Path(tmp) / "generator.onnx")
            Path(tmp, "generator.json").write_text(json.dumps(sidecar(gen, path)))
            rt = GeneratorRuntime(path, threads)
        gen.eval()
        rng = np.random.default_rng(0)
        res = {
            "model": model or f"random {kind} K={experts} H={hidden}",
            "kind": kind,
            "experts": experts,
            "hidden": hidden,
            "parameters": gen.sizes()["parameters"],
            "threads": threads,
            "batches": {},
        }
        for b in (1, 2):
            x = rng.standard_normal((b, gen.x_mean.numel())).astype(np.float32)
            xt = torch.from_numpy(x)

            def eager(xt=xt):
                with torch.inference_mode():
                    return gen(xt.unsqueeze(1)) if gen.stateful else gen(xt)

            ort_t, torch_t = _time_pair(lambda x=x: rt.run(x), eager, iters)
            res["batches"][b] = {"ort": ort_t, "torch": torch_t, "ratio": ort_t["median_ms"] / torch_t["median_ms"]}
    return res


def bench_training(experts: int, hidden: int, threads: int, steps: int, batch: int) -> dict:
    """Samples/s of MoE training steps (forward, MSE, backward, AdamW) on in-memory random batches."""
    import torch

    from fightdemo.nets.train import make_optimizer

    torch.set_num_threads(threads)
    gen = _random_generator("moe", experts, hidden).train()
    opt = make_optimizer(gen.net.parameters(), 1e-4, 2.5e-3)
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.standard_normal((batch, gen.x_mean.numel())).astype(np.float32))
    y = torch.from_numpy(rng.standard_normal((batch, gen.y_mean.numel())).astype(np.float32))

    def step():
        loss = torch.mean((gen.forward_normalised(gen.normalise(x))[0] - gen.normalise_y(y)) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for _ in range(5):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    dt = time.perf_counter() - t0
    return {
        "experts": experts,
        "hidden": hidden,
        "batch": batch,
        "steps": steps,
        "samples_per_s": steps * batch / dt,
        "ms_per_step": dt / steps * 1e3,
        "fused_adamw": bool(opt.defaults.get("fused")),
    }


def bench_reading(data_dir: str | None, batch: int, batches: int = 200) -> dict:
    """Rows/s of batch gathering (sorted random rows) from a memmapped dataset."""
    from fightdemo.layout import GENERATOR_INPUT, GENERATOR_OUTPUT
    from fightdemo.nets import data as D

    with tempfile.TemporaryDirectory() as tmp:
        if data_dir:
            ds = D.open_dataset(data_dir)
        else:
            n = 16384
            for name, size in (("X", GENERATOR_INPUT.size), ("Y", GENERATOR_OUTPUT.size)):
                a = np.lib.format.open_memmap(os.path.join(tmp, f"{name}.npy"), "w+", np.float32, (n, size))
                a[:] = 1.0
                a.flush()
                del a
            X, Y = (
                np.load(os.path.join(tmp, "X.npy"), mmap_mode="r"),
                np.load(os.path.join(tmp, "Y.npy"), mmap_mode="r"),
            )
            ds = D.GeneratorData(Path(tmp), X, Y, {"clips": []})
        n = ds.X.shape[0]
        rows = np.arange(n, dtype=np.int64)
        order = np.random.default_rng(0).permutation(n)[: batch * batches]
        t0 = time.perf_counter()
        count = sum(len(xb) for xb, _ in D.batches(ds, rows, order, batch, prefetch=0))
        dt = time.perf_counter() - t0
        del ds
    return {
        "source": data_dir or "temporary random memmap (page cache)",
        "rows_per_s": count / dt,
        "ms_per_batch": dt / max(1, len(order) // batch) * 1e3,
    }


def format_results(r: dict) -> str:
    lines = []
    if "latency" in r:
        lat = r["latency"]
        lines += [
            f"generator latency: {lat['model']}, {lat['parameters']:,} parameters, {lat['threads']} threads",
            f"{'batch':>5}  {'ort median':>10}  {'ort p95':>8}  {'torch median':>12}  {'torch p95':>9}  "
            f"{'ort/torch':>9}",
        ]
        for b, v in lat["batches"].items():
            lines.append(
                f"{b:>5}  {v['ort']['median_ms']:>8.3f}ms  {v['ort']['p95_ms']:>6.3f}ms  "
                f"{v['torch']['median_ms']:>10.3f}ms  "
                f"{v['torch']['p95_ms']:>7.3f}ms  {v['ratio']:>9.2f}"
            )
        b2 = lat["batches"][2]["ort"]["median_ms"]
        lines.append(
            f"budget: two fighters <= {BUDGET_MS} ms median -> {b2:.3f} ms ({'ok' if b2 <= BUDGET_MS else 'OVER'})"
        )
    if "training" in r:
        t = r["training"]
        lines.append(
            f"training: K={t['experts']} H={t['hidden']} batch {t['batch']}: {t['samples_per_s']:,.0f} samples/s "
            f"({t['ms_per_step']:.1f} ms/step over {t['steps']} steps, fused AdamW {t['fused_adamw']})"
        )
    if "reading" in r:
        d = r["reading"]
        lines.append(
            f"batch reading: {d['rows_per_s']:,.0f} rows/s ({d['ms_per_batch']:.2f} ms per batch) from {d['source']}"
        )
    return "\n".join(lines)


def sim_record(sim: dict) -> dict:
    """The simulation results as the ``--json`` file keeps them (``simulation``: the rows older checkouts wrote
    there, which ``--sim-baseline`` reads)."""
    return {
        "simulation": sim["fighters"],
        "simulation_matches": sim["matches"],
        "simulation_baseline": sim["baseline"],
        "simulation_baseline_matches": sim.get("baseline_matches"),
        "simulation_baseline_matches_note": sim.get("baseline_matches_note"),
        "simulation_rollback": sim.get("rollback"),
        "simulation_threads": sim.get("threads"),
        "simulation_host": sim.get("host"),
    }


def show_sim(r: dict) -> str:
    """The simulation tables of a ``--json`` file, as the run printed them (and the start-up line)."""
    from fightdemo.evals.bench_sim import format_sim

    if "simulation" not in r:
        raise ValueError("this JSON holds no simulation rows (run fightdemo bench --only sim --json FILE)")
    threads = {n: {int(b): {int(t): v for t, v in by.items()} for b, by in rep.items()}
               for n, rep in (r.get("simulation_threads") or {}).items()}  # fmt: skip
    sim = {
        "fighters": r["simulation"],
        "matches": r.get("simulation_matches"),
        "baseline": r.get("simulation_baseline"),
        "baseline_matches": r.get("simulation_baseline_matches"),
        "baseline_matches_note": r.get("simulation_baseline_matches_note"),
        "rollback": r.get("simulation_rollback"),
        "threads": threads,
        "host": r.get("simulation_host"),
    }
    text = format_sim(sim)
    if r.get("startup"):
        from fightdemo.evals.bench_startup import format_startup

        text += "\n" + format_startup(r["startup"])
    return text


def run_bench(args: argparse.Namespace) -> int:
    """Run the generator benchmark section (and the simulation / render sections asked for); prints tables, writes JSON
    if asked."""
    r: dict = {}
    if args.show:
        print(show_sim(json.loads(Path(args.show).read_text())))
        return 0
    if not args.only:
        r["latency"] = bench_latency(args.model, args.experts, args.hidden, args.threads, args.iters)
        if args.train_steps > 0:
            r["training"] = bench_training(args.experts, args.hidden, args.threads, args.train_steps, args.train_batch)
            r["reading"] = bench_reading(args.data, args.train_batch)
        print(format_results(r))
    if args.sim or args.only == "sim":
        from fightdemo.evals.bench_sim import bench_sims, format_sim
        from fightdemo.game.models import load_models

        models = load_models(args.models)  # as the game runs them, whatever --threads says
        if args.sim_baseline and not Path(args.sim_baseline, "fightdemo").is_dir():
            raise ValueError(f"{args.sim_baseline}: not a fightdemo checkout (no fightdemo/ package in it)")
        sim = bench_sims(
            models,
            (1, 2),
            rounds=args.sim_rounds,
            matches=tuple(args.sim_matches),
            baseline=args.sim_baseline,
            models_folder=args.models,
        )
        r |= sim_record(sim)
        print(format_sim(sim))
        if args.sim_startup:
            from fightdemo.evals.bench_startup import bench_startup, format_startup

            r["startup"] = bench_startup()
            print(format_startup(r["startup"]))
    if args.render or args.only == "render":
        from fightdemo.evals.bench_render import bench_render, format_render

        r["render"] = bench_render()
        print(format_render(r["render"]))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0
