"""``fightdemo report``: re-measure the numbers the README quotes on this machine and write them down.

Every section runs the same code as its own command (named in the report beside its numbers), on the shipped models,
and the results go to ``docs/results.md`` (tables) and ``docs/results.json`` (everything measured). Sections that need
data the repository does not ship (the generator's dataset for Tables 1 and 2, an imported clip library for the
layering evaluation) run only when it is given. ``quick`` shortens every section (fewer frames, seconds, trials and
calls) for a pass in a few minutes; its numbers are marked as such and are not the README's.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fightdemo import resources
from fightdemo.game.models import Models, load_models

SECTIONS = ("moves", "generator", "behaviours", "layering", "showcase", "ai", "strikes", "soak", "bench")


@dataclass(frozen=True)
class Sizes:
    """How long each section runs: the full report's sizes and the quick pass's."""

    generator_frames: int
    layering_frames: int
    ai_seconds: float
    strike_trials: int
    soak_seconds: float
    bench_iters: int
    sim_rounds: int


FULL = Sizes(600, 150, 600.0, 10, 600.0, 1000, 6)
QUICK = Sizes(60, 60, 60.0, 3, 60.0, 200, 2)


def int8_matmul_exact() -> bool | None:
    """Whether onnxruntime's uint8 x int8 MatMulInteger (the shipped int8 networks' products) is exact on this CPU.

    Without VNNI, x86 kernels sum pairs of products in int16 with saturation (onnxruntime's quantisation guide: use
    ``reduce_range`` on such CPUs); with VNNI the sums are exact. Where it is not exact, the networks' outputs, and so
    the motion hash, differ from a VNNI machine's. None: onnx or onnxruntime missing."""
    try:
        import onnxruntime as ort
        from onnx import TensorProto, helper
    except ImportError:
        return None
    import numpy as np

    k = 64
    graph = helper.make_graph(
        [helper.make_node("MatMulInteger", ["a", "b"], ["y"])],
        "saturation",
        [
            helper.make_tensor_value_info("a", TensorProto.UINT8, [1, k]),
            helper.make_tensor_value_info("b", TensorProto.INT8, [k, 1]),
        ],
        [helper.make_tensor_value_info("y", TensorProto.INT32, [1, 1])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    so = ort.SessionOptions()
    so.log_severity_level = 3
    sess = ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])
    a, b = np.full((1, k), 255, np.uint8), np.full((k, 1), 127, np.int8)
    return bool(sess.run(None, {"a": a, "b": b})[0][0, 0] == 255 * 127 * k)


def machine() -> dict:
    """The CPU the numbers were measured on (model, cores, the vector extensions onnxruntime's kernels choose by)."""
    info = {"platform": platform.platform(), "python": platform.python_version(), "cores": os.cpu_count()}
    try:
        text = Path("/proc/cpuinfo").read_text()
        model = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")), None)
        flags = next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), [])
        info["cpu"] = model
        info["vector_flags"] = sorted(f for f in flags if f.startswith(("avx", "fma", "amx")) or f == "avx_vnni")
    except OSError:
        info["cpu"] = platform.processor() or None
    try:
        import onnxruntime

        info["onnxruntime"] = onnxruntime.__version__
    except ImportError:
        pass
    info["int8_matmul_exact"] = int8_matmul_exact()
    return info


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
        )
        return out.stdout.strip() + ("+changes" if dirty.stdout.strip() else "") if out.returncode == 0 else None
    except OSError:
        return None


def _moves(models: Models) -> dict:
    kinds = {k: sum(s.kind == k for s in models.strikes) for k in ("punch", "kick", "signature")}
    auto = {k: sum(s.kind == k and s.origin == "auto" for s in models.strikes) for k in kinds}
    return {"all": kinds, "cut_from_clips": auto, "moves_file_error": models.moves_error}


def _generator(models_dir: Path, data: str, sizes: Sizes, work: Path) -> dict:
    from fightdemo.evals.generator import EvalConfig, evaluate_generators, peaks_summary

    cfg = EvalConfig(
        data=data,
        models=[str(models_dir / "generator.onnx")],
        out=str(work / "generator_eval"),
        max_frames=sizes.generator_frames,
        table2=True,
        progress=False,
    )
    res = evaluate_generators(cfg)
    (name,) = res
    r = res[name]
    return {
        "model": name,
        "table1": {k: v for k, v in r.items() if not k.startswith("_")},
        "table2": r.get("_table2", {}),
        "strike_peaks": peaks_summary(r.get("_strikes", [])),
        "strike_clips": r.get("_strikes", []),
        "max_frames": sizes.generator_frames,
    }


def _behaviours(models: Models) -> dict:
    from fightdemo.evals.behaviours import evaluate_behaviours, fidelity_summary, strike_fidelity

    rows = evaluate_behaviours(models)
    fid = strike_fidelity(models)
    return {"rows": rows, "strike_fidelity": fidelity_summary(fid), "strikes": fid}


def _layering(models: Models, clips: str, sizes: Sizes, work: Path) -> dict:
    from fightdemo.evals.layering import evaluate_layering

    return evaluate_layering(clips, models.generator, work / "layering_eval", frames=sizes.layering_frames)


def _run(models: Models, script, **kw) -> dict:
    from fightdemo.game.runner import run

    s = run(script, models, **kw)
    return {k: v for k, v in s.items() if k not in ("final_roots",)}


def _showcase(models: Models) -> dict:
    from fightdemo.input.script import ScriptInput

    path = resources.script_path("showcase")
    return {
        "targeting_on": _run(models, ScriptInput(path)),
        "targeting_off": _run(models, ScriptInput(path), targeting=False),
    }


def _ai(models: Models, sizes: Sizes, seed: int) -> dict:
    from fightdemo.input.script import ScriptInput, random_script

    return _run(models, ScriptInput(random_script(sizes.ai_seconds, seed=seed)), ai_both=True) | {
        "seconds": sizes.ai_seconds,
        "seed": seed,
    }


def _strikes(models: Models, sizes: Sizes) -> dict:
    from fightdemo.evals.strikes import strike_rates

    return strike_rates(models, trials=sizes.strike_trials)


def _soak(models: Models, sizes: Sizes) -> dict:
    from fightdemo.evals.soak import soak

    return soak(models, sizes.soak_seconds, fighters=1, seed=0)


def _bench(models_dir: Path, sizes: Sizes) -> dict:
    from fightdemo.evals.bench_sim import bench_sims

    out: dict = {}
    try:  # the generator call against torch eager needs torch (the train extra)
        from fightdemo.evals.bench import bench_latency

        out["latency"] = bench_latency(str(models_dir / "generator.onnx"), 8, 512, 2, sizes.bench_iters)
    except ImportError as e:
        out["latency"] = {"skipped": f"needs torch ({e})"}
    out["simulation"] = bench_sims(load_models(models_dir), (1, 2), rounds=sizes.sim_rounds)
    return out


def build_report(
    models_dir: str | Path | None = None,
    data: str | None = None,
    clips: str | None = None,
    quick: bool = False,
    only: tuple[str, ...] = SECTIONS,
    ai_seed: int = 0,
    log=print,
) -> dict:
    """Measure every section in ``only`` that can run (a progress line per section through ``log``); returns the
    results (each section's numbers, its wall time, or why it was skipped)."""
    models_dir = resources.models_dir(models_dir)
    sizes = QUICK if quick else FULL
    models = load_models(models_dir, threads=2)
    out = {
        "quick": quick,
        "sizes": sizes.__dict__,
        "machine": machine(),
        "commit": _commit(),
        "started_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "sections": {},
    }
    from fightdemo.game.rules import load_rules
    from fightdemo.net.probe import probe

    out["probe"] = probe(models, load_rules())  # what another machine must match to play the same motion
    wanted = [s for s in SECTIONS if s in only]
    with tempfile.TemporaryDirectory(prefix="fightdemo-report-") as tmp:
        work = Path(tmp)
        jobs = {
            "moves": lambda: _moves(models),
            "generator": (lambda: _generator(models_dir, data, sizes, work)) if data else None,
            "behaviours": lambda: _behaviours(models),
            "layering": (lambda: _layering(models, clips, sizes, work)) if clips else None,
            "showcase": lambda: _showcase(models),
            "ai": lambda: _ai(models, sizes, ai_seed),
            "strikes": lambda: _strikes(models, sizes),
            "soak": lambda: _soak(models, sizes),
            "bench": lambda: _bench(models_dir, sizes),
        }
        why = {"generator": "no dataset given (--data)", "layering": "no clip library given (--clips)"}
        for n, name in enumerate(wanted, 1):
            job = jobs[name]
            if job is None:
                out["sections"][name] = {"skipped": why[name]}
                log(f"report: [{n}/{len(wanted)}] {name}: skipped ({why[name]})")
                continue
            log(f"report: [{n}/{len(wanted)}] {name} ...")
            t0 = time.perf_counter()
            result = job()
            seconds = time.perf_counter() - t0
            out["sections"][name] = {"result": result, "seconds": round(seconds, 1)}
            log(f"report: [{n}/{len(wanted)}] {name}: done in {seconds:.0f} s")
    return out


def _f(v, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def _combat_row(name: str, command: str, s: dict) -> str:
    kinds = s.get("reaction_kinds") or {}
    return (
        f"| {name} | `{command}` | {s['attacks_launched']} / {s['attacks_in_range']} / {s['attacks_interrupted']} | "
        f"{_f(s['hit_rate_in_range'])} ({s['hits_in_range']}/{s['attacks_in_range']}; "
        f"{_f(s['hit_rate_in_range_not_avoided'])} not avoided) | {s['attacks_reacted_to']} / {s['reacted_missed']} "
        f"({_f(s['avoid_miss_rate'])}; {s['blocked']} blocked) | {s['reactions']} ({kinds.get('stumble', 0)}, "
        f"{kinds.get('fall', 0)}), {s['stumble_direction_agrees']}/{s['stumble_direction_checked']} "
        f"(min cos {_f(s['stumble_direction_cos_min'])}) | `{s['motion_sha256'][:8]}` |"
    )


def format_report(r: dict) -> str:
    """``docs/results.md`` from :func:`build_report`'s results."""
    m, sec = r["machine"], r["sections"]
    lines = [
        "# Measured results",
        "",
        "Written by `fightdemo report"
        + (" --quick" if r["quick"] else "")
        + "`: every number below was measured by it on the machine and code named here, with the command beside it "
        "that measures the same on its own. Copy figures into other pages from here; never type them.",
        "",
        f"- code: `{r['commit']}`, measured from {r['started_utc']} UTC"
        + (" (**quick pass**: shortened sections, not the README's figures)" if r["quick"] else ""),
        f"- machine: {m.get('cpu')}, {m.get('cores')} cores, {', '.join(m.get('vector_flags') or []) or '?'}; "
        f"{m.get('platform')}, Python {m.get('python')}, onnxruntime {m.get('onnxruntime')}",
    ]
    exact = m.get("int8_matmul_exact")
    if exact is not None:
        lines.append(
            "- int8 products (onnxruntime MatMulInteger, uint8 x int8): "
            + (
                "exact on this CPU"
                if exact
                else "**saturating** on this CPU (no VNNI: pairs of products summed in int16), so the int8 networks' "
                "outputs and the motion hashes below differ from a VNNI machine's"
            )
        )
    if r.get("probe"):
        from fightdemo.net.probe import probe_lines

        lines.append(
            "- determinism probe (`fightdemo probe`; netplay peers must match it): "
            + "; ".join(probe_lines(r["probe"])[2:])
        )
    lines.append("")
    for name, s in sec.items():
        if "skipped" in s:
            lines += [f"## {name}", "", f"Skipped: {s['skipped']}.", ""]
            continue
        res, secs = s["result"], s["seconds"]
        head = f"## {name} ({secs:.0f} s)"
        if name == "moves":
            a, c = res["all"], res["cut_from_clips"]
            lines += [
                head,
                "",
                "`fightdemo moves`: "
                f"{a['punch']} punches and arm strikes, {a['kick']} kicks, {a['signature']} signature moves in the "
                f"move set ({c['punch']} / {c['kick']} / {c['signature']} cut from the clips, the rest from "
                "assets/moves.toml)"
                + (f"; moves file refused: {res['moves_file_error']}" if res["moves_file_error"] else "")
                + ".",
                "",
            ]
        elif name == "generator":
            t1, t2 = res["table1"], res["table2"]
            lines += [
                head,
                "",
                f"`fightdemo eval generator --data DATASET --models models/generator.onnx --table2 --max-frames "
                f"{res['max_frames']}` (onnxruntime, the shipped int8 file). Table 1, the training clips:",
                "",
                "| category | clips | frames | cm | deg |",
                "| --- | ---: | ---: | ---: | ---: |",
            ]
            lines += [
                f"| {c} | {v['clips']} | {v['frames']} | {v['cm']:.2f} | {v['deg']:.2f} |" for c, v in t1.items() if v
            ]
            lines += [
                "",
                "Table 2, unseen motion:",
                "",
                "| class | clips | frames | cm | deg |",
                "| --- | ---: | ---: | ---: | ---: |",
            ]
            lines += [
                f"| {c} | {t2[c]['clips']} | {t2[c]['frames']} | {t2[c]['cm']:.2f} | {t2[c]['deg']:.2f} |"
                for c in ("within", "between", "outside")
                if c in t2
            ]
            peaks = res.get("strike_peaks") or {}
            if peaks:
                lines += [
                    "",
                    "Strike peaks: each punch and kick training clip (mirrors included) rolled out under its own "
                    "control series, the peak of its furthest-reaching limb against the clip's (kicks: foot height; "
                    "punches: hand reach from the chest):",
                    "",
                    "| kind | clips | ratio to the clip: lowest / median / highest |",
                    "| --- | ---: | ---: |",
                ]
                lines += [
                    f"| {k} | {v['clips']} | {v['ratio_min']:.2f} / {v['ratio_median']:.2f} / {v['ratio_max']:.2f} |"
                    for k, v in peaks.items()
                ]
            lines.append("")
        elif name == "behaviours":
            from fightdemo.evals.behaviours import format_behaviours

            fid = res["strike_fidelity"]
            lines += [head, "", "`fightdemo eval behaviours`:", "", format_behaviours(res["rows"]), ""]
            lines += [
                "Every strike of the move set played alone from standing, against its clip (`evals.behaviours."
                "strike_fidelity`): punches and arm strikes, the hand's horizontal distance from the chest; kicks, the "
                "foot's height.",
                "",
                "| kind | moves | ratio to the clip: min / median / max | at least 90 % | at least 95 % |",
                "| --- | ---: | ---: | ---: | ---: |",
            ]
            lines += [
                f"| {k} | {v['moves']} | {v['ratio_min']:.2f} / {v['ratio_median']:.2f} / {v['ratio_max']:.2f} | "
                f"{v['at_least_90pct']} | {v['at_least_95pct']} |"
                for k, v in fid.items()
            ]
            lines.append("")
        elif name == "layering":
            lines += [
                head,
                "",
                "`fightdemo eval layering --clips LIBRARY`:",
                "",
                "| pair | foot skating cm/s ours / naive | jitter m/s³ ours / naive | tracking cm ours / naive |",
                "| --- | ---: | ---: | ---: |",
            ]
            for pair, v in res.items():
                o, n = v["ours"], v["naive"]
                lines.append(
                    f"| {pair} | {o['foot_skating_cm_per_s']:.1f} / {n['foot_skating_cm_per_s']:.1f} | "
                    f"{o['jitter_m_per_s3']:.0f} / {n['jitter_m_per_s3']:.0f} | {o['tracking_cm']:.1f} / "
                    f"{n['tracking_cm']:.1f} |"
                )
            lines.append("")
        elif name in ("showcase", "ai"):
            if name == "showcase":
                rows = [
                    (
                        "targeting on",
                        "fightdemo run --script assets/scripts/showcase.toml --no-rules",
                        res["targeting_on"],
                    ),
                    (
                        "targeting off",
                        "fightdemo run --script assets/scripts/showcase.toml --no-rules --no-targeting",
                        res["targeting_off"],
                    ),
                ]
            else:
                cmd = f"fightdemo run --random {res['seconds']:.0f} --ai-both --no-rules --seed {res['seed']}"
                rows = [(f"{res['seconds'] / 60:.0f} min AI vs AI", cmd, res)]
            lines += [
                head,
                "",
                "| run | command | launched / in range / cut off | hit rate in range | reacted to / missed | reactions "
                "(stumble, fall), direction agrees | motion |",
                "| --- | --- | ---: | ---: | ---: | ---: | --- |",
            ]
            lines += [_combat_row(*row) for row in rows]
            lines.append("")
        elif name == "strikes":
            lines += [
                head,
                "",
                f"`python -m fightdemo.evals.strikes --trials {next(iter(res.values()))['trials']}`: hit rate of one "
                "strike at a standing opponent 0.9-1.3 m away within 0.5 rad of straight ahead.",
                "",
                "| kind | targeting on | targeting off | on, opponent avoids |",
                "| --- | ---: | ---: | ---: |",
            ]
            lines += [
                f"| {k} | {v['targeting_on']:.2f} | {v['targeting_off']:.2f} | {v['targeting_on_avoiding']:.2f} |"
                for k, v in res.items()
            ]
            lines.append("")
        elif name == "soak":
            lines += [
                head,
                "",
                f"`fightdemo soak --seconds {res['seconds']:.0f}`: {res['frames']:,} steps, "
                f"{'no NaN' if res['finite'] else 'NaN found'}, head at least {res['min_head_above_hips_m']:.2f} m "
                f"above the hips, bone lengths within {res['max_bone_length_error_m']:.1e} m, resident memory "
                f"{res['rss_mb'][0]:.0f} -> {res['rss_mb'][-1]:.0f} MB ({res['rss_growth_mb']:+.1f} MB after the "
                "first minute).",
                "",
            ]
        elif name == "bench":
            from fightdemo.evals.bench_sim import format_sim

            lines += [head, ""]
            lat = res["latency"]
            if "skipped" in lat:
                lines += [f"Generator latency skipped: {lat['skipped']}.", ""]
            else:
                lines += [
                    "`fightdemo bench --model models/generator.onnx --train-steps 0`:",
                    "",
                    "| batch | onnxruntime median | p95 | torch eager median | ort / torch |",
                    "| ---: | ---: | ---: | ---: | ---: |",
                ]
                for batch, row in lat["batches"].items():
                    lines.append(
                        f"| {batch} | {row['ort']['median_ms']:.2f} ms | {row['ort']['p95_ms']:.2f} ms | "
                        f"{row['torch']['median_ms']:.2f} ms | {row['ratio']:.2f} |"
                    )
                lines.append("")
            lines += ["`fightdemo bench --only sim`:", "", format_sim(res["simulation"]), ""]
    return "\n".join(lines)


def write_report(r: dict, out: str | Path) -> tuple[Path, Path]:
    """``out`` (markdown) and the same name with .json (everything measured)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(format_report(r))
    js = out.with_suffix(".json")
    js.write_text(json.dumps(r, indent=1, default=str))
    return out, js


def main_report(args) -> int:
    only = tuple(args.only) if args.only else SECTIONS
    r = build_report(
        args.models, args.data, args.clips, args.quick, only, args.seed, log=lambda s: print(s, file=sys.stderr)
    )
    md, js = write_report(r, args.out)
    print(f"wrote {md} and {js}")
    return 0
