"""CLI wiring of the measurement commands: ``eval generator|behaviours|layering``, ``soak`` and ``bench``.

``register(subparsers)`` adds them to the main parser; every handler is ``func(args) -> int``. The measurement
package is imported only from here and from itself: the game and the networks never reach it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fightdemo.evals.bench import add_bench_args, run_bench
from fightdemo.nets.cli import HelpFormatter


def _eval_generator(args: argparse.Namespace) -> int:
    from fightdemo.evals.generator import EvalConfig, evaluate_generators

    cfg = EvalConfig(
        data=args.data,
        models=args.models,
        out=args.out,
        clips=args.clips or [],
        heldout=args.heldout,
        mirrored=args.mirrored,
        max_frames=args.max_frames,
        threads=args.threads,
        plot_clip=args.plot_clip,
        walk_clip=args.walk_clip,
        punch_clip=args.punch_clip,
        combo_clip=args.combo_clip,
        table2=args.table2,
    )
    evaluate_generators(cfg)
    print(f"wrote {args.out}/README.md, results.json and plots")
    return 0


def _eval_behaviours(args: argparse.Namespace) -> int:
    import json

    from fightdemo.evals.behaviours import evaluate_behaviours, format_behaviours
    from fightdemo.game.models import load_models

    rows = evaluate_behaviours(load_models(args.models))
    print(format_behaviours(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


def _eval_layering(args: argparse.Namespace) -> int:
    from fightdemo.evals.layering import evaluate_layering
    from fightdemo.nets.runtime import load_model

    results = evaluate_layering(args.clips, load_model(args.model, "generator"), args.out, frames=args.frames)
    for name, r in results.items():
        o, n = r["ours"], r["naive"]
        print(
            f"{name}: skating {o['foot_skating_cm_per_s']:.1f} vs {n['foot_skating_cm_per_s']:.1f} cm/s, "
            f"jitter {o['jitter_m_per_s3']:.0f} vs {n['jitter_m_per_s3']:.0f} m/s^3 (ours vs naive)"
        )
    print(f"wrote {args.out}/README.md, results.json and layering.png")
    return 0


def _soak(args: argparse.Namespace) -> int:
    import json

    from fightdemo.evals.soak import soak
    from fightdemo.game.models import load_models

    r = soak(load_models(args.models), args.seconds, fighters=args.fighters, seed=args.seed, progress=True)
    ok = r["finite"] and r["min_head_above_hips_m"] > 0 and r["max_bone_length_error_m"] < 1e-6
    print(
        f"{r['frames']:,} frames ({r['seconds']:.0f} s) x {r['fighters']} fighter(s) in {r['wall_s']:.0f} s: "
        f"{'no NaN' if r['finite'] else 'NaN found'}, head at least {r['min_head_above_hips_m']:.2f} m above the hips, "
        f"bone lengths within {r['max_bone_length_error_m']:.1e} m, memory {r['rss_mb'][0]:.0f} -> "
        f"{r['rss_mb'][-1]:.0f} MB "
        f"(growth after the first minute {r['rss_growth_mb']:+.1f} MB)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0 if ok else 1


def register(subparsers) -> None:
    """Add ``eval``, ``soak`` and ``bench`` to an argparse subparsers object."""
    ev = subparsers.add_parser("eval", help="evaluate networks", description="Evaluate trained networks.")
    esub = ev.add_subparsers(dest="what", required=True, metavar="WHAT")
    e = esub.add_parser(
        "generator",
        formatter_class=HelpFormatter,
        help="autoregressive tracking error of generators (paper Tables 1 and 2)",
        description="Run each model autoregressively along reference clips (pose input = its own previous "
        "prediction, control series = the reference's) and report joint position (cm) and rotation "
        "(deg) deviation per category (locomotion, punch, kick, other) as a markdown table, with "
        "trajectory and gating-weight plots.",
    )
    e.add_argument("--data", required=True, help="dataset folder")
    e.add_argument(
        "--models",
        nargs="+",
        required=True,
        help="run folders (their best.pt) or checkpoint files, e.g. runs/moe runs/mlp",
    )
    e.add_argument("--out", default="docs/generator_eval", help="folder for README.md, results.json and the plots")
    e.add_argument(
        "--clips",
        nargs="*",
        help="evaluate clips whose names match these patterns (fnmatch, e.g. 'punch*') instead of a split",
    )
    e.add_argument(
        "--heldout", action="store_true", help="evaluate the validation (held-out) clips: Table 2 style, unseen motion"
    )
    e.add_argument("--mirrored", action="store_true", help="include mirrored copies of the clips")
    e.add_argument("--max-frames", type=int, default=600, help="frames per clip from its start (0: whole clips)")
    e.add_argument("--threads", type=int, default=2, help="torch threads")
    e.add_argument("--plot-clip", help="clip for the trajectory plot (default: the first punch clip)")
    e.add_argument("--walk-clip", help="walking clip of the gating plot (default: the first locomotion clip)")
    e.add_argument("--punch-clip", help="punch clip of the gating plot (default: the first punch clip)")
    e.add_argument("--combo-clip", help="combined-action clip for the gating plot (left out if not given)")
    e.add_argument(
        "--table2",
        action="store_true",
        help="also the paper's Table 2: within (held-out clips of seen labels), "
        "between (layered combinations such as walk legs + punch arms) and outside "
        "(held-out clips of labels absent from training)",
    )
    e.set_defaults(func=_eval_generator)

    beh = esub.add_parser(
        "behaviours",
        formatter_class=HelpFormatter,
        help="each behaviour of one fighter on the shipped models, measured",
        description="Command one fighter from standing (walk, run, sprint, sidestep, turn on the spot, stop, idle, "
        "punch, kick, walk punch, low kick, aimed punch) and print what it did: root speeds against the "
        "commanded ones, foot skating, jitter, punch reach, kick height, the right stick's offsets.",
    )
    beh.add_argument("--models", default=None, help="folder with the models (default: models/)")
    beh.add_argument("--json", default=None, help="also write the rows as JSON here")
    beh.set_defaults(func=_eval_behaviours)

    lay = esub.add_parser(
        "layering",
        formatter_class=HelpFormatter,
        help="neural layering vs naive pose-level layering (the paper's claim)",
        description="Combine pairs of behaviours (walk + punch, kick legs + punch arms, idle + punch, punch + "
        "height offset) through the generator and by per-bone override of joint rotations, and "
        "report foot skating, ground penetration, jitter and tracking of the layered channels.",
    )
    lay.add_argument("--clips", required=True, help="clip library made by 'fightdemo data import'")
    lay.add_argument(
        "--model", default="models/generator.onnx", help="exported generator (default: models/generator.onnx)"
    )
    lay.add_argument("--out", default="docs/layering_eval", help="folder for README.md, results.json and layering.png")
    lay.add_argument("--frames", type=int, default=150, help="frames per pair at 30 Hz (default 150)")
    lay.set_defaults(func=_eval_layering)

    soak = subparsers.add_parser(
        "soak",
        help="minutes of random input through the whole step: no NaN, upright, exact bones, flat memory",
        description="Drive the fighters with a seeded random input script (sticks, sprints, aim offsets, every "
        "attack button) for --seconds of simulated time and report the invariants' worst values: NaN, "
        "head above hips, bone-length error, and the resident memory sampled every simulated minute.",
    )
    soak.add_argument("--seconds", type=float, default=600.0, help="simulated seconds (default 600: ten minutes)")
    soak.add_argument(
        "--fighters", type=int, choices=(1, 2), default=1, help="fighters on the random input (default 1)"
    )
    soak.add_argument("--seed", type=int, default=0, help="seed of the random script (default 0)")
    soak.add_argument("--models", default=None, help="folder with the models (default: models/)")
    soak.add_argument("--json", default=None, help="also write the report as JSON here")
    soak.set_defaults(func=_soak)

    b = subparsers.add_parser(
        "bench",
        formatter_class=HelpFormatter,
        help="measure performance against the design budgets",
        description="Generator latency at batch 1 and 2 in onnxruntime vs torch eager (median, p95, ratio) "
        "and training throughput; prints a table, --json writes it. --only sim: the 30 Hz step against its own "
        "network calls, many matches stepped together and the start-up (docs/performance.md).",
    )
    add_bench_args(b)
    b.set_defaults(func=run_bench)
