"""CLI wiring of the measurement commands: ``eval generator|behaviours|layering|modules``, ``soak`` and ``bench``.

``register(subparsers)`` adds them to the main parser; every handler is ``func(args) -> int``. The measurement
package is imported only from here and from itself: the game and the networks never reach it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fightdemo import resources
from fightdemo.evals.bench import add_bench_args, run_bench
from fightdemo.nets.cli import HelpFormatter


def _eval_modules(args: argparse.Namespace) -> int:
    import json

    from fightdemo.evals.modules import evaluate, table
    from fightdemo.game.models import load_models

    report = evaluate(
        load_models(args.models),
        Path(args.pairs),
        per_strike=args.per_strike,
        seed=args.seed,
        ai_seconds=args.ai_seconds,
        progress=not args.quiet,
        parts=tuple(args.only or ("avoidance", "targeting")),
    )
    print(table(report))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0


def _eval_generator(args: argparse.Namespace) -> int:
    from fightdemo.evals.generator import EvalConfig, evaluate_generators

    clips = args.clips or []
    paths = [c for c in clips if Path(c).exists()]
    if paths and len(paths) != len(clips):
        raise ValueError(
            "--clips takes either name patterns or paths (BVH files/folders, clip libraries), not both; "
            f"not found: {', '.join(c for c in clips if c not in paths)}"
        )
    if not paths and not args.data:
        raise ValueError("give --data DATASET, or --clips PATH with BVH files or a clip library to build one from")
    cfg = EvalConfig(
        data=args.data,
        models=args.models,
        out=args.out,
        clips=[] if paths else clips,
        sources=paths,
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

    results = evaluate_layering(
        args.clips,
        load_model(args.model or resources.models_dir() / "generator.onnx", "generator"),
        args.out,
        frames=args.frames,
    )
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


def _eval_difficulty(args: argparse.Namespace) -> int:
    import json

    from fightdemo.evals.difficulty import difficulty_matches, format_difficulty
    from fightdemo.game.ai import ai_level
    from fightdemo.game.rules import load_rules

    a, b = (v.strip() for v in args.levels.split(","))
    ai_level(a), ai_level(b)
    rows = difficulty_matches(
        args.models, load_rules(args.rules), a, b, args.matches, args.seed, args.max_seconds, args.jobs
    )
    print(format_difficulty(rows, a, b))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


def _report(args: argparse.Namespace) -> int:
    from fightdemo.evals.report import main_report

    return main_report(args)


def register(subparsers) -> None:
    """Add ``eval``, ``soak``, ``bench`` and ``report`` to an argparse subparsers object."""
    ev = subparsers.add_parser("eval", help="evaluate networks", description="Evaluate trained networks.")
    esub = ev.add_subparsers(dest="what", required=True, metavar="WHAT")
    e = esub.add_parser(
        "generator",
        formatter_class=HelpFormatter,
        help="autoregressive tracking error of generators (paper Tables 1 and 2)",
        description="Run each model autoregressively along reference clips (pose input = its own previous "
        "prediction, control series = the reference's) and report joint position (cm) and rotation "
        "(deg) deviation per category (locomotion, punch, kick, other) as a markdown table, with "
        "trajectory and gating-weight plots. Models are training checkpoints (run in torch) or exported .onnx "
        "files (run through onnxruntime, as the game runs them), side by side. Examples: the shipped model on its "
        "dataset, both tables: --data data/dataset --models models/generator.onnx --table2; a checkpoint against "
        "its export: --data data/dataset --models runs/moe models/generator.onnx; BVH files the model never saw: "
        "--clips my_bvh/ --models models/generator.onnx --table2.",
    )
    e.add_argument("--data", help="dataset folder (made by 'fightdemo data build'); not needed with --clips PATH")
    e.add_argument(
        "--models",
        nargs="+",
        required=True,
        help="run folders (their best.pt), checkpoint files or exported .onnx files, e.g. runs/moe "
        "models/generator.onnx",
    )
    e.add_argument("--out", default="docs/generator_eval", help="folder for README.md, results.json and the plots")
    e.add_argument(
        "--clips",
        nargs="*",
        help="name patterns (fnmatch, e.g. 'punch*'): evaluate the dataset's clips that match instead of a split; or "
        "paths (BVH files, folders of them, clip libraries from 'fightdemo data import'): import and build them on "
        "the fly and evaluate every clip (Table 2: within/outside by the model's training labels)",
    )
    e.add_argument(
        "--heldout", action="store_true", help="evaluate the validation (held-out) clips: Table 2 style, unseen motion"
    )
    e.add_argument("--mirrored", action="store_true", help="include mirrored copies of the clips")
    e.add_argument("--max-frames", type=int, default=600, help="frames per clip from its start (0: whole clips)")
    e.add_argument("--threads", type=int, default=2, help="torch / onnxruntime threads")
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

    dif = esub.add_parser(
        "difficulty",
        formatter_class=HelpFormatter,
        help="the opponent AI's difficulty levels against each other in seeded headless matches",
        description="Play seeded AI-vs-AI matches (the shipped rules, sides alternating by seed) between two "
        "difficulty levels and print every match and the share each level won. One match is "
        "'fightdemo run --random MAX --ai-both --difficulty A,B --seed K'.",
    )
    dif.add_argument("--levels", default="hard,easy", help="two levels, easy|normal|hard (default hard,easy)")
    dif.add_argument("--matches", type=int, default=20, help="matches, seeds --seed, --seed+1, ... (default 20)")
    dif.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    dif.add_argument(
        "--max-seconds", type=float, default=300.0, help="a match still going after this long is unfinished (300)"
    )
    dif.add_argument("--rules", default=None, help="match rules (default: assets/rules.toml)")
    dif.add_argument("--jobs", type=int, default=1, help="matches played at once in worker processes (default 1)")
    dif.add_argument("--models", default=None, help="folder with the models (default: models/)")
    dif.add_argument("--json", default=None, help="also write the rows as JSON here")
    dif.set_defaults(func=_eval_difficulty)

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
        "--model", default=None, help="exported generator (default: generator.onnx of the models folder in use)"
    )
    lay.add_argument("--out", default="docs/layering_eval", help="folder for README.md, results.json and layering.png")
    lay.add_argument("--frames", type=int, default=150, help="frames per pair at 30 Hz (default 150)")
    lay.set_defaults(func=_eval_layering)

    mod = esub.add_parser(
        "modules",
        formatter_class=HelpFormatter,
        help="learned avoidance and targeting networks against motion matching and the analytic redirect",
        description="On the strikes `fightdemo data escapes` and `data aims` held out, at placements drawn with a "
        "seed of their own: the avoid rate of a defender who presses avoid 1, 4 and 8 frames after the launch (strikes "
        "that land on a defender who only stands), the hit rate of targeted strikes on a standing defender, foot "
        "skating and jerk of the resulting motion, and --ai-seconds of AI vs AI with each choice (the default is "
        "`fightdemo run --random 600 --ai-both`). Every duel is the game's own step. Prints the tables; --json "
        "writes the report.",
    )
    mod.add_argument(
        "--pairs",
        default="data/escapes",
        help="folder of `fightdemo data escapes` or `data aims`: its escapes.json or aims.json names the held-out "
        "strikes (default: data/escapes)",
    )
    mod.add_argument("--models", default=None, help="folder with the models (default: models/)")
    mod.add_argument("--per-strike", type=int, default=2, help="placements per held-out strike")
    mod.add_argument("--seed", type=int, default=1, help="seed of the placements and the AI runs")
    mod.add_argument("--ai-seconds", type=float, default=600.0, help="seconds of each AI vs AI run (0: none)")
    mod.add_argument(
        "--only", nargs="*", choices=("avoidance", "targeting"), help="the duels of these modules only (default: both)"
    )
    mod.add_argument("--json", default=None, help="also write the report as JSON here")
    mod.add_argument("--quiet", action="store_true", help="no progress bars")
    mod.set_defaults(func=_eval_modules)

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

    from fightdemo.evals.report import SECTIONS

    rep = subparsers.add_parser(
        "report",
        formatter_class=HelpFormatter,
        help="re-measure the numbers the README quotes and write docs/results.md + docs/results.json",
        description="Run every measurement the README quotes on this machine, on the shipped models, and write the "
        "results with the machine, the code's commit and the command that measures each on its own: the move set "
        "(fightdemo moves), Tables 1 and 2 (eval generator, with --data), the behaviours and every strike against "
        "its clip (eval behaviours), neural vs naive layering (eval layering, with --clips), the showcase with "
        "targeting on and off, ten minutes of AI vs AI, strike trials, the soak and the benchmarks (generator "
        "latency, simulation step). A progress line per section goes to stderr. Full: about an hour on this 2-core "
        "machine with a dataset (Tables 1-2 about 2 min, the AI run and the soak most of it); --quick: a few "
        "minutes, every section shortened (its numbers are marked as a quick pass).",
    )
    rep.add_argument("--out", default="docs/results.md", help="markdown to write; the JSON goes beside it")
    rep.add_argument("--data", help="generator dataset (fightdemo data build) for Tables 1 and 2; skipped without")
    rep.add_argument(
        "--clips", help="clip library (fightdemo data import) for the layering evaluation; skipped without"
    )
    rep.add_argument("--models", default=None, help="folder with the models (default: models/)")
    rep.add_argument("--quick", action="store_true", help="a short pass: fewer frames, seconds, trials and calls")
    rep.add_argument(
        "--only", nargs="+", choices=SECTIONS, metavar="SECTION", help=f"only these: {', '.join(SECTIONS)}"
    )
    rep.add_argument("--seed", type=int, default=0, help="seed of the AI-vs-AI run's random script")
    rep.set_defaults(func=_report)
