"""The ``fightdemo`` command line: play, run headless, record; data import/build/stats, training, evaluation, export,
benchmarks."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fightdemo import __version__, resources
from fightdemo.interrupt import complete_lines, keep, run_command

EPILOG = """\
play:
  fightdemo play                                            # the game window (fighter 2 is the AI; --players 2)
  fightdemo run --script assets/scripts/showcase.toml       # the same game headless: JSON lines, --export-bvh
  fightdemo run --script showcase --export-gltf fight.glb   # the fight as skinned, animated glTF for Blender
  fightdemo run --random 300 --ai-both --difficulty hard,easy   # AI against AI until the match is over
  fightdemo run --random 60 --ai-both --matches 16          # 16 AI-vs-AI matches stepped together
  fightdemo record --script assets/scripts/showcase.toml --out fight.mp4
train your own:
  fightdemo data import ../shared/data --out data/clips     # BVH -> canonical skeleton, 30 Hz
  fightdemo data build --clips data/clips --out data/dataset  # features for the generator (+ mirrored)
  fightdemo data stats data/dataset
  fightdemo train generator --data data/dataset --out runs/moe
  fightdemo export --checkpoint runs/moe/best.pt --out models/generator.onnx --int8
measure:
  fightdemo eval behaviours | eval layering --clips data/clips | soak | bench
your own files (over the shipped models, layer masks, scripts, gamepad mappings):
  --models / --layers / --script FILE, else $FIGHTDEMO_HOME (default ~/.config/fightdemo): models/, layers.toml,
  scripts/NAME.toml, gamecontrollerdb.txt
"""


def _cmd_import(args: argparse.Namespace) -> int:
    from fightdemo.mocap.library import import_library

    entries, errors = import_library(args.paths, args.out, map_path=args.map, jobs=args.jobs, progress=not args.quiet)
    frames = sum(e["frames"] for e in entries)
    print(f"imported {len(entries)} clips, {frames:,} frames ({frames / 30 / 3600:.2f} h at 30 Hz) into {args.out}")
    if errors:
        print(f"skipped {len(errors)} file(s):", file=sys.stderr)
        for e in errors:
            print(f"  {e.reason}", file=sys.stderr)
    return 0 if entries else 1


def _cmd_build(args: argparse.Namespace) -> int:
    from fightdemo.dataset import build_dataset, dataset_stats
    from fightdemo.mocap.library import library_status

    status = library_status(args.clips)
    if status:
        print(status, file=sys.stderr)
    keep(f"nothing usable: {args.out} is half-written; run the command again")
    build_dataset(
        args.clips,
        args.out,
        mirrored=not args.no_mirror,
        sources=args.source,
        progress=not args.quiet,
        network=args.network,
        labels=args.labels,
    )
    print(dataset_stats(args.out))
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    from fightdemo.dataset import dataset_stats

    print(dataset_stats(args.dataset))
    return 0


def _cmd_clipdb(args: argparse.Namespace) -> int:
    from fightdemo.control.attacks import find_strikes
    from fightdemo.control.clipdb import DEFAULT_LABELS, add_steps, build_clipdb, load_clipdb, save_clipdb

    if args.add_steps_to:  # append in place: the clips already there stay byte for byte as they are
        db, added = add_steps(load_clipdb(args.add_steps_to), args.clips)
        if added:
            save_clipdb(db, args.add_steps_to)
        print(f"{args.add_steps_to}: {len(added)} step cuts added ({', '.join(added) or 'it had them all'})")
        return 0
    db = build_clipdb(args.clips, tuple(args.labels or DEFAULT_LABELS))
    added = []
    if not args.no_steps:
        db, added = add_steps(db, args.clips)
    save_clipdb(db, args.out)
    strikes = find_strikes(db)
    kinds = {k: sum(s.kind == k for s in strikes) for k in ("punch", "kick", "signature")}
    print(
        f"wrote {args.out}: {len(db.clips)} clips, {sum(c['frames'] for c in db.clips):,} frames "
        f"({len(added)} step cuts); "
        f"strikes found: {kinds['punch']} punches, {kinds['kick']} kicks, {kinds['signature']} signature moves"
    )
    return 0


def _cmd_escapes(args: argparse.Namespace) -> int:
    from fightdemo.control.clipdb import load_clipdb
    from fightdemo.game.escape_search import (
        GAME_SKATE_COST,
        SKATE_COST,
        TRAVEL_COST,
        rescore,
        synthesise_escapes,
        synthesise_escapes_in_game,
    )
    from fightdemo.resources import models_dir

    db_path = models_dir(args.models) / "clips.npz"
    common = {"seed": args.seed, "hold_out": args.hold_out, "progress": not args.quiet, "jobs_n": args.jobs}
    costs = {
        "travel_cost": TRAVEL_COST if args.travel_cost is None else args.travel_cost,
        "skate_cost": (SKATE_COST if args.rigid else GAME_SKATE_COST) if args.skate_cost is None else args.skate_cost,
    }
    if args.rescore:
        s = rescore(args.out, **costs)
        kinds = ", ".join(f"{v} {k}" for k, v in sorted(s["best_kind"].items()))
        rates = " ".join(f"+{d}: {100 * r:.0f}%" for d, r in s["best_escapes_per_delay"].items())
        print(
            f"rescored {args.out} (travel {costs['travel_cost']}/m, skating {costs['skate_cost']} per cm/s): "
            f"best escape: {kinds}\nthe best escape escapes (in the game) at delay {rates}"
        )
        return 0
    if args.clips is None:
        raise ValueError("data escapes: --clips is required (except with --rescore)")
    if args.rigid:
        if args.skate_cost is not None or args.travel_cost is not None:
            raise ValueError("data escapes: --rigid scores with its own costs (--skate-cost/--travel-cost: the game's)")
        s = synthesise_escapes(
            args.clips,
            load_clipdb(db_path),
            args.out,
            per_strike=args.per_strike or 12,
            mirrored=not args.no_mirror,
            **common,
        )
    else:
        s = synthesise_escapes_in_game(
            args.clips,
            models_dir(args.models),
            args.out,
            per_strike=args.per_strike,
            top=args.top,
            offset_step=args.offset_step,
            **costs,
            **common,
        )
    kinds = ", ".join(f"{v} {k}" for k, v in sorted(s["best_kind"].items()))
    rates = " ".join(f"+{d}: {100 * r:.0f}%" for d, r in s["best_escapes_per_delay"].items())
    print(
        f"wrote {args.out}: {s['rows']:,} situations of {s['training_strikes']} strikes against "
        f"{len(s['escapes'])} escapes of {db_path} in {s['seconds']:.0f} s; best escape: {kinds}\n"
        f"the best escape escapes ({'rigid replay' if args.rigid else 'in the game'}) at delay {rates}"
    )
    return 0


def _cmd_aims(args: argparse.Namespace) -> int:
    from fightdemo.game.aim_search import synthesise_aims
    from fightdemo.resources import models_dir

    s = synthesise_aims(
        args.clips,
        models_dir(args.models),
        args.out,
        per_strike=args.per_strike,
        seed=args.seed,
        hold_out=args.hold_out,
        progress=not args.quiet,
        jobs_n=args.jobs,
        moving=args.moving,
        prewalk=args.prewalk,
    )
    print(
        f"wrote {args.out}: {s['rows']:,} placements of {s['training_strikes']} strikes x {len(s['aims'])} aims in "
        f"{s['seconds']:.0f} s ({s['held_out_strikes']} strikes held out)\n"
        f"the strike lands with the best aim in {100 * s['best_aim_lands']:.1f} % of placements, with the analytic "
        f"redirect's aim in {100 * s['analytic_aim_lands']:.1f} %"
    )
    return 0


def _cmd_moves(args: argparse.Namespace) -> int:
    import json

    from fightdemo import resources
    from fightdemo.control.clipdb import load_clipdb
    from fightdemo.control.moves import format_moves, move_rows
    from fightdemo.game.models import FILES, move_set

    folder = resources.models_dir(args.models)
    clips, strikes, error = move_set(load_clipdb(folder / FILES["clips"]), None if args.no_file else args.moves)
    rows = move_rows(clips, strikes)
    print(json.dumps(rows, indent=1) if args.json else format_moves(rows))
    if error:
        print(f"fightdemo: error: {error} (the game plays the moves above, without that file's)", file=sys.stderr)
        return 2
    return 0


def _cmd_preview(args: argparse.Namespace) -> int:
    from fightdemo.mocap.preview import render_preview

    for i, label in enumerate(render_preview(args.files, args.out, args.frame, args.map)):
        print(f"{i + 1} (left to right): {label}")
    print(f"wrote {args.out}")
    return 0


def _cmd_layout(args: argparse.Namespace) -> int:
    from fightdemo.layout import LAYOUTS

    for lay in LAYOUTS.values():
        print(lay.describe(), f"\n{lay.name}: {lay.size} values\n")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    import json

    from fightdemo.game.models import load_models
    from fightdemo.game.runner import run

    if (args.script is None) == (args.random is None):
        raise ValueError("give either --script FILE or --random SECONDS")
    if args.matches < 1:
        raise ValueError(f"--matches must be at least 1, got {args.matches}")
    if args.matches > 1:
        return _run_matches(args)
    if args.sync_test is not None:
        return _run_sync_test(args)
    if args.character and not args.export_gltf:
        raise ValueError("--character only changes the body of --export-gltf; give --export-gltf FILE.glb")
    script, seed, rules, levels = _run_inputs(args)
    export = _gltf_export(args) if args.export_gltf else None  # a bad --character fails before the run
    models = load_models(args.models, layers=args.layers, moves=args.moves)
    if args.out:
        keep(lambda: f"{complete_lines(args.out)} complete JSON lines in {args.out} (the frames so far)")
    else:
        keep("nothing (without --out the results are printed at the end)")
    summary = run(
        script,
        models,
        frames=args.frames,
        out=Path(args.out) if args.out else None,
        export_bvh=Path(args.export_bvh) if args.export_bvh else None,
        seed=seed,
        targeting=not args.no_targeting,
        ai_both=args.ai_both,
        on_motion=export,
        rules=rules,
        replay=None if args.no_replay else Path(args.save_replay),
        ai_levels=levels,
    )
    if args.export_gltf:
        summary["gltf"] = args.export_gltf
    print(json.dumps(summary, indent=1))
    if "match" in summary:
        print(f"result: {summary['match']['result']}")
    if not args.no_replay:
        print(f"replay: {args.save_replay} (fightdemo run --script {args.save_replay} plays it again)", file=sys.stderr)
    return 0 if summary["finite"] else 1


def _run_inputs(args: argparse.Namespace):
    """``run``'s script (``--script`` or ``--random``), seed (``--seed``, else the script's, else 0), rules (None with
    ``--no-rules``) and AI levels (``--difficulty``)."""
    from fightdemo.game.rules import load_rules
    from fightdemo.input.script import ScriptInput, random_script

    script = (
        ScriptInput(resources.script_path(args.script))
        if args.script
        else ScriptInput(random_script(args.random, seed=args.seed or 0))
    )
    seed = args.seed if args.seed is not None else script.seed if script.seed is not None else 0
    rules = None if args.no_rules else load_rules(args.rules)
    levels = tuple(v.strip() for v in args.difficulty.split(",")) if args.difficulty else ()
    return script, seed, rules, levels


def _run_sync_test(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from fightdemo.game.models import load_models
    from fightdemo.game.rollback import sync_test

    if args.out or args.export_bvh or args.export_gltf:
        raise ValueError("--sync-test checks determinism only: run without --out, --export-bvh and --export-gltf")
    script, seed, rules, levels = _run_inputs(args)
    models = load_models(args.models, layers=args.layers, moves=args.moves)

    def command(fighter: int, frame: int):
        c = script.command(fighter, frame)
        return replace(c, ai=True) if args.ai_both else c

    result = sync_test(
        command,
        models,
        rules,
        args.frames or script.frames,
        window=args.sync_test,
        seed=seed,
        targeting=not args.no_targeting,
        ai_levels=levels,
        progress=sys.stderr.isatty(),
    )
    print(result.line())
    return 0 if result.ok else 1


def _gltf_export(args: argparse.Namespace):
    """The ``on_motion`` callback of ``run --export-gltf``: the mannequin, or the --character, as the body."""

    from fightdemo.app.cli import character_from_args
    from fightdemo.render.gltf_export import write_fight_glb
    from fightdemo.render.mannequin import build_mannequin

    folder = Path(args.export_gltf).parent
    if not folder.is_dir():
        raise FileNotFoundError(f"{args.export_gltf}: the folder {folder} does not exist")
    character = character_from_args(args)
    mesh, inverse_bind = (character.mesh, character.inverse_bind) if character else (build_mannequin(), None)
    return lambda motions: write_fight_glb(args.export_gltf, motions, mesh, inverse_bind)


def _run_matches(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from fightdemo.game.matches import format_matches, run_matches
    from fightdemo.game.models import load_models
    from fightdemo.input.script import ScriptInput, random_script

    if args.out or args.export_bvh or args.export_gltf:
        raise ValueError(
            "--out, --export-bvh and --export-gltf record one match: run it alone (--seed S without --matches)"
        )
    seeds = [(args.seed or 0) + m for m in range(args.matches)]
    scripts = [
        ScriptInput(resources.script_path(args.script))
        if args.script
        else ScriptInput(random_script(args.random, seed=s))
        for s in seeds
    ]
    models = load_models(args.models, layers=args.layers, moves=args.moves)
    result = run_matches(
        scripts,
        models,
        seeds,
        frames=args.frames,
        targeting=not args.no_targeting,
        ai_both=args.ai_both,
        progress=sys.stderr.isatty(),
    )
    print(format_matches(result))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0 if result["totals"]["finite"] else 1


def build_parser() -> argparse.ArgumentParser:
    from fightdemo.app.cli import add_character_args

    parser = argparse.ArgumentParser(
        prog="fightdemo", description=__doc__, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"fightdemo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    data = sub.add_parser(
        "data",
        help="import mocap, build and inspect the training dataset",
        description="Mocap import and the generator's training dataset.",
    )
    dsub = data.add_subparsers(dest="data_command", metavar="STEP", required=True)
    imp = dsub.add_parser(
        "import",
        help="read BVH files/folders onto the canonical skeleton at 30 Hz",
        description="Read BVH files and folders (any channel/rotation order, 30/60/120 fps), retarget "
        "them onto the canonical 21-joint skeleton at 30 Hz and write a clip library. "
        "Bandai Namco, AMP humanoid (Reallusion), DeepMimic and CMU layouts are detected "
        "by their joint names; give --map for any other skeleton. A file that cannot be "
        "read is reported and skipped.",
    )
    imp.add_argument("paths", nargs="+", help="BVH files or folders (searched recursively)")
    imp.add_argument("--out", required=True, help="clip library folder to write (index.json + one .npz per clip)")
    imp.add_argument(
        "--map",
        help='TOML skeleton map for your own skeleton: a [joints] table of canonical = "yours" '
        "(see fightdemo/mocap/skeletons/*.toml)",
    )
    imp.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per CPU core)")
    imp.add_argument("--quiet", action="store_true", help="no progress bar")
    imp.set_defaults(func=_cmd_import)

    build = dsub.add_parser(
        "build",
        help="write a network's training dataset from a clip library",
        description="Compute the generator's inputs (control series, pose, gating) and targets "
        "(next pose, contacts, root update) for every frame, with mirrored copies, "
        "into memory-mappable .npy files and meta.json; or, with --network locomotion, "
        "the locomotion module's (root trajectory, key-joint state, foot phases -> "
        "future control series and phase update).",
    )
    build.add_argument("--clips", required=True, help="clip library made by 'fightdemo data import'")
    build.add_argument("--out", required=True, help="dataset folder to write")
    build.add_argument("--no-mirror", action="store_true", help="skip the mirrored (left/right swapped) copies")
    build.add_argument("--source", nargs="*", help="only clips of these sources (bandai, reallusion, deepmimic, ...)")
    build.add_argument(
        "--network",
        default="generator",
        choices=["generator", "locomotion"],
        help="whose training pairs: the motion generator's (all clips) or the locomotion module's "
        "(walk, run, turn and idle clips, with the feet's local motion phases) (default: generator)",
    )
    build.add_argument(
        "--labels",
        nargs="*",
        help="only clips with these labels (default: all for the generator, walk run turn idle for locomotion)",
    )
    build.add_argument("--quiet", action="store_true", help="no progress bar")
    build.set_defaults(func=_cmd_build)

    stats = dsub.add_parser("stats", help="frames, hours, per-label counts and mean/std of a dataset")
    stats.add_argument("dataset", help="dataset folder made by 'fightdemo data build'")
    stats.set_defaults(func=_cmd_stats)

    cdb = dsub.add_parser(
        "clipdb",
        help="write the reference clip database (attacks, idles, reactions) the game plays",
        description="Store the key-joint trajectories of the reference clips (punch, kick, slash, combo, idle, "
        "dodge, block, fall, getup, taunt by default) compactly for the attack, idle and reaction "
        "modules; strikes are cut from them at run time.",
    )
    cdb.add_argument("--clips", required=True, help="clip library made by 'fightdemo data import'")
    cdb.add_argument(
        "--out", default="models/clips.npz", help="database to write (.npz + .json index) (default: models/clips.npz)"
    )
    cdb.add_argument("--labels", nargs="*", help="clip labels to keep (default: the reference labels above)")
    cdb.add_argument(
        "--no-steps",
        action="store_true",
        help="leave out the steps back and aside (the first frames of the library's WalkBackward02, WalkLeft02, "
        "WalkRight02, RunBackward, RunLeft, RunRight), which the learned avoidance may pick as escapes",
    )
    cdb.add_argument(
        "--add-steps-to",
        metavar="NPZ",
        help="append the step cuts an existing database lacks, in place (its other clips stay as they are)",
    )
    cdb.set_defaults(func=_cmd_clipdb)

    pre = dsub.add_parser(
        "preview",
        help="render imported clips side by side on the mannequin (PNG) to check retargeting",
        description="Import each BVH file onto the canonical skeleton and render them side by side on the "
        "mannequin, facing right, at one frame (default: each clip's peak, where a hand or foot is "
        "highest), offscreen through EGL.",
    )
    pre.add_argument("files", nargs="+", help="BVH files, left to right")
    pre.add_argument("--out", default="preview.png", help="PNG to write (default: preview.png)")
    pre.add_argument("--frame", type=int, help="frame at 30 Hz to show (default: each clip's peak)")
    pre.add_argument("--map", help="TOML skeleton map for your own skeleton")
    pre.set_defaults(func=_cmd_preview)

    aim = dsub.add_parser(
        "aims",
        help="score every aim of each strike and placement in the game (the targeting network's data)",
        description="For each training strike of the move set at placements drawn as `fightdemo eval modules` "
        "draws them, aim the strike at each of 36 points round the defender (its head, chest or hips, deeper "
        "along the line of the strike and sideways; the analytic redirect's aim is one of them) and play it in the "
        "game's own step (generator, redirect, combat), against a defender who stands (--moving: also walks): "
        "each aim scores 1 when the strike hits, less 0.1 per metre between the aim and where the clip's limb "
        "peaks as cut, so the smallest change that lands scores best. "
        "Every score is a target of the network. Writes OUT/targeting (for `fightdemo train targeting`) and "
        "OUT/aims.json (the held-out strikes, the same as `fightdemo data escapes` with the same --seed and "
        "--hold-out). About 20 minutes on 2 cores.",
    )
    aim.add_argument("--clips", required=True, help="clip library made by 'fightdemo data import'")
    aim.add_argument("--out", required=True, help="folder to write aims.json and targeting/ to")
    aim.add_argument("--models", default=None, help="folder of the move set and networks played (default: models/)")
    aim.add_argument("--per-strike", type=int, default=16, help="placements drawn per training strike (default: 16)")
    aim.add_argument(
        "--moving",
        type=int,
        default=0,
        help="walks of the defender (seeded directions, 0.6 of the stick) each placement is also played with; the "
        "score is the mean over them and standing (default: 0, a defender who stands)",
    )
    aim.add_argument(
        "--prewalk",
        type=int,
        default=0,
        help="with --moving: the walks start this many frames before the launch, so the defender is already moving "
        "when the strike starts (as in a fight), each walk its own training row (default: 0, from the launch)",
    )
    aim.add_argument("--seed", type=int, default=0, help="seed of the held-out strikes and the placements (default: 0)")
    aim.add_argument("--hold-out", type=float, default=0.2, help="share of each kind's strikes left out (default: 0.2)")
    aim.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    aim.add_argument("--quiet", action="store_true", help="no progress bar")
    aim.set_defaults(func=_cmd_aims)

    esc = dsub.add_parser(
        "escapes",
        help="score every escape of each strike, placement and delay in the game (the avoidance network's data)",
        description="For each training strike of the move set at placements where it lands on a defender who only "
        "stands, and for each reaction delay (0-12 frames), play every escape of the clip database (its dodge, "
        "block, parry and step clips at start offsets every 12 frames) in the game's own step (generator, "
        "redirect, combat) and score each (not hit or blocked, clearance, travel, skating): every score is a "
        "target of the network, the best the label, with the input row the game built at the press. --top plays "
        "only the best of a rigid replay's ranking; --rigid scores by the rigid replay alone (offsets every 6 "
        "frames; faster, measured worse in the game). Writes OUT/avoidance (for `fightdemo train avoidance`) and "
        "OUT/escapes.json (the held-out strikes for "
        "`fightdemo eval modules --pairs OUT`) and what the game did with every escape (OUT/avoidance/outcomes.npz, "
        "which --rescore weighs again with other costs in seconds). About 40 minutes on 2 cores.",
    )
    esc.add_argument("--clips", default=None, help="clip library made by 'fightdemo data import' (required)")
    esc.add_argument("--out", required=True, help="folder to write escapes.json and avoidance/ to")
    esc.add_argument(
        "--models", default=None, help="folder with clips.npz, whose escapes are searched (default: models/)"
    )
    esc.add_argument(
        "--per-strike", type=int, default=None, help="placements drawn per strike (default: 5; --rigid: 12, and mirror)"
    )
    esc.add_argument(
        "--top", type=int, default=None, help="play only the rigid replay's best TOP escapes in the game (default: all)"
    )
    esc.add_argument(
        "--offset-step", type=int, default=None, help="frames between an escape clip's start offsets (default: 12)"
    )
    esc.add_argument("--rigid", action="store_true", help="label by the rigid replay alone (no game)")
    esc.add_argument(
        "--skate-cost",
        type=float,
        default=None,
        help="score lost per cm/s of the defender's skating in the game (default: 0.01)",
    )
    esc.add_argument(
        "--travel-cost", type=float, default=None, help="score lost per metre the defender travels (default: 0.05)"
    )
    esc.add_argument(
        "--rescore",
        action="store_true",
        help="weigh the outcomes an in-game search stored in OUT again with these costs (no game; rows unchanged)",
    )
    esc.add_argument("--seed", type=int, default=0, help="seed of the held-out strikes and the placements (default: 0)")
    esc.add_argument("--hold-out", type=float, default=0.2, help="share of each kind's strikes left out (default: 0.2)")
    esc.add_argument("--no-mirror", action="store_true", help="--rigid: skip the mirrored strikes")
    esc.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    esc.add_argument("--quiet", action="store_true", help="no progress bar")
    esc.set_defaults(func=_cmd_escapes)

    lay = dsub.add_parser("layout", help="print every named slice of the network input and output vectors")
    lay.set_defaults(func=_cmd_layout)

    from fightdemo.control.moves import DEFAULT_PATH as MOVES_PATH

    mv = sub.add_parser(
        "moves",
        help="list the move set: every strike the buttons launch, and the designer's moves from assets/moves.toml",
        description="List every move the game plays: the strikes cut from the attack clips of the clip database "
        "(models/clips.npz) that go at an opponent in front, then the moves added in assets/moves.toml. Per move: "
        "the button (A punch, X kick, B signature, LT/RT advanced), its kind, the striking limb, the source clip "
        "and frames, the peak frame, the reach (a hand's distance from the chest) or height (a foot's) at the peak, "
        "and the targeted peak (the limb's position at the peak, in metres in the fighter's root space when it "
        "launches: x right, y up, z forward), which the targeting moves onto the opponent. A broken moves file is "
        "an error naming its file and line (exit code 2); the game then plays without it.",
    )
    mv.add_argument("--moves", default=str(MOVES_PATH), help="the designer's moves file (default: assets/moves.toml)")
    mv.add_argument("--no-file", action="store_true", help="only the strikes cut from the clips")
    mv.add_argument("--models", default=None, help="folder with clips.npz (default: models/)")
    mv.add_argument("--json", action="store_true", help="one JSON object per move instead of the table")
    mv.set_defaults(func=_cmd_moves)

    run = sub.add_parser(
        "run",
        help="run the game headless from an input script (no window)",
        description="Run the fixed-step 30 Hz simulation headless, driven by an input script "
        "(assets/scripts/*.toml: timelines of stick and button events per fighter), "
        "writing per-frame JSON lines and optionally the generated motion as BVH. Two fighters play a match "
        "(assets/rules.toml: health, best of three rounds, timer, KO) that ends the run; the last line is its "
        "result. Every run writes a replay, an input script of both fighters' commands per frame that reproduces "
        "it bit for bit.",
    )
    run.add_argument("--script", help="input script: a TOML file, or a shipped script by name (showcase, walk_punch)")
    run.add_argument(
        "--random",
        type=float,
        metavar="SECONDS",
        help="instead of a script: a seeded random script of this length "
        "(fightdemo.input.script.random_script, seed --seed)",
    )
    run.add_argument(
        "--ai-both",
        action="store_true",
        help="hand both fighters to the opponent AI (e.g. --random 600 --ai-both: 10 minutes of AI vs AI)",
    )
    run.add_argument(
        "--no-targeting",
        action="store_true",
        help="play strikes as cut from their clips, not redirected onto the opponent (to compare hit rates)",
    )
    run.add_argument("--frames", type=int, help="frames to simulate at 30 Hz (default: the script's length)")
    run.add_argument("--out", help="per-frame metrics as JSON lines (root, speed, behaviours, contacts, stage timings)")
    run.add_argument(
        "--export-bvh",
        help="write the generated motion as BVH on the canonical skeleton, 30 fps, cm "
        "(one file per fighter, suffixed _fighter1/_fighter2 when two fight)",
    )
    run.add_argument(
        "--export-gltf",
        metavar="FILE.glb",
        help="write both fighters as skinned meshes with their animation (30 fps) as one glTF 2.0 binary, for "
        "Blender, three.js and other tools (the mannequin, or --character)",
    )
    add_character_args(run)
    run.add_argument(
        "--models",
        default=None,
        help="models folder (default: ~/.config/fightdemo/models/ if it holds a whole set, else the shipped models)",
    )
    run.add_argument(
        "--layers",
        default=None,
        help="layer mask config (default: ~/.config/fightdemo/layers.toml if present, else the shipped one)",
    )
    run.add_argument("--moves", default=str(MOVES_PATH), help="the designer's moves (default: assets/moves.toml)")
    run.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the fighters' random choices (idle clips, strikes) and of --random's script (default: the "
        "script's 'seed', else 0); with --matches, match m (from 0) is seeded SEED + m",
    )
    run.add_argument(
        "--rules",
        default=None,
        help="match rules (TOML: health, rounds, timer, damage, hit-stop; default: assets/rules.toml). Two fighters "
        "play a best-of-three match that ends the run when it is over; the summary's 'match' and the last line say who "
        "won",
    )
    run.add_argument("--no-rules", action="store_true", help="no match: the plain fight, as long as the script")
    run.add_argument(
        "--difficulty",
        help="opponent AI difficulty per fighter, easy|normal|hard, comma-separated (e.g. hard,easy with --ai-both)",
    )
    run.add_argument(
        "--save-replay",
        default="replays/last_run.toml",
        metavar="FILE",
        help="input script of both fighters' commands per frame, the AI's included, written after the run: "
        "'fightdemo run --script FILE' reproduces it bit for bit (default: replays/last_run.toml)",
    )
    run.add_argument("--no-replay", action="store_true", help="write no replay")
    run.add_argument(
        "--matches",
        type=int,
        default=1,
        metavar="N",
        help="step N independent two-fighter matches together, each network called once per step for all 2N "
        "fighters, and print one line per match plus totals (e.g. --random 60 --ai-both --matches 16: 16 "
        "AI-vs-AI minutes at once). The int8 networks quantise each call's activations together, so a match's "
        "motion depends on the batch it ran in; the same N and seeds repeat it exactly (default 1)",
    )
    run.add_argument("--json", metavar="PATH", help="with --matches: also write every match's summary and the totals")
    run.add_argument(
        "--sync-test",
        type=int,
        metavar="N",
        help="GGPO's sync test instead of a plain run: after every frame restore the match N frames back from its "
        "snapshot, re-simulate them and stop at the first frame whose checksum differs, naming the field (e.g. "
        "--random 600 --ai-both --sync-test 4; a match that ends starts again until the frames run out)",
    )
    run.set_defaults(func=_cmd_run)

    from fightdemo.app.cli import register as register_app

    register_app(sub)

    from fightdemo.evals.cli import register as register_evals
    from fightdemo.nets.cli import register as register_nets

    register_nets(sub)
    register_evals(sub)
    from fightdemo.net.headless import register as register_netplay

    register_netplay(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(argv) if argv is not None else sys.argv[1:]  # the command as typed, for training recipes
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return run_command(args.func, args, exit_now=argv is None)
    except (FileNotFoundError, ValueError) as e:
        print(f"fightdemo: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
