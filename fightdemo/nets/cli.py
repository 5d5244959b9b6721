"""CLI wiring of the network commands: ``train NETWORK`` (generator, locomotion) and ``export``.

``register(subparsers)`` adds them to the main parser; every handler is ``func(args) -> int``.
Heavy imports (torch) happen inside the handlers, so ``fightdemo --help`` stays fast.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from fightdemo.interrupt import keep
from fightdemo.layout import NETWORKS


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in its help, except where the help states its own or there is none (None, a flag's
    False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is None or action.default is False:
            return text
        return super()._get_help_string(action)


def _train(args: argparse.Namespace) -> int:
    from fightdemo.nets.train import TrainConfig, train_network

    cfg = TrainConfig(
        data=args.data,
        out=args.out,
        model=args.model,
        experts=args.experts,
        hidden=args.hidden,
        gating_hidden=args.gating_hidden,
        dropout=args.dropout,
        window=args.window,
        epochs=args.epochs,
        batch=args.batch,
        lr=args.lr,
        weight_decay=args.weight_decay,
        restart_period=args.restart_period,
        restart_mult=args.restart_mult,
        seed=args.seed,
        val_fraction=args.val_fraction,
        max_samples=args.max_samples,
        subset=args.subset,
        threads=args.threads,
        resume=args.resume,
        progress=not args.no_progress,
        network=args.what,
        balance=args.balance,
        init=args.init,
        command=shlex.join(["fightdemo", *getattr(args, "argv", sys.argv[1:])]),
    )
    last = Path(args.out) / "last.pt"
    if args.resume and last.exists():
        keep(f"{last} as it was (no further epoch finished); continue with the same command and --resume")
    else:
        keep("nothing (no epoch finished)")
    r = train_network(cfg)
    if r["rank"] == 0:
        print(f"done: best validation loss {r['best_val']:.5f}; checkpoints in {r['out']} (best.pt, last.pt)")
    return 0


def _export(args: argparse.Namespace) -> int:
    from fightdemo.nets.export import export_checkpoint, sidecar_path

    meta = export_checkpoint(
        args.checkpoint,
        args.out,
        check=not args.no_check,
        half_weights=args.half_weights,
        int8=args.int8,
        int4=args.int4,
        exact=args.exact,
    )
    m = meta["model"]
    print(
        f"wrote {args.out} ({meta['network']} {m['kind']}, {m['parameters']:,} parameters, sha256 "
        f"{meta['sha256'][:12]}) and {sidecar_path(args.out)}"
    )
    if "export_parity_max_abs" in meta:
        print(f"onnxruntime vs torch max |diff| on random inputs: {meta['export_parity_max_abs']:.2e}")
    if "half_weights_deviation_max_abs" in meta:
        print(f"float16 weight storage vs the float32 model: max |diff| {meta['half_weights_deviation_max_abs']:.2e}")
    if "quantised_deviation_mean_abs" in meta:
        print(
            f"{meta['weights']} vs the float32 model: mean |diff| {meta['quantised_deviation_mean_abs']:.2e} "
            f"(max {meta['export_parity_max_abs']:.2e})"
        )
    return 0


_TRAIN_HELP = {
    "generator": (
        "train the motion generator (MoE) or a baseline (MLP, LSTM)",
        "Train the motion generator on a dataset from `fightdemo data build`",
    ),
    "locomotion": (
        "train the locomotion module (MoE, paper appendix A.1) or a baseline (MLP, LSTM)",
        "Train the locomotion module (the generator's expert architecture, gated by the feet's motion phases) on a "
        "locomotion dataset",
    ),
    "avoidance": (
        "train the avoidance module (MoE, paper appendix A.4) on escapes scored in the game",
        "Train the avoidance module (opponent's series, own pose and limb distances -> a score per escape, gated by "
        "the opponent's future key-joint speeds) on OUT/avoidance of `fightdemo data escapes`",
    ),
    "targeting": (
        "train the targeting module (MoE, paper appendix A.3) on aims scored in the game",
        "Train the targeting module (strike's series, opponent's key joints and root -> a score per aim round the "
        "opponent, gated by the strike's future key-joint speeds) on OUT/targeting of `fightdemo data aims`",
    ),
}


def add_train_args(g: argparse.ArgumentParser) -> None:
    """The options of every ``train NETWORK`` command."""
    g.add_argument("--data", required=True, help="dataset folder (X.npy, Y.npy, meta.json)")
    g.add_argument("--out", required=True, help="run folder for checkpoints, config.json and log.jsonl, e.g. runs/moe")
    g.add_argument(
        "--model",
        choices=("moe", "mlp", "lstm"),
        default="moe",
        help="moe: mixture of experts (the paper's generator); mlp, lstm: Table 1 baselines",
    )
    g.add_argument("--experts", type=int, default=8, help="number of experts K (moe)")
    g.add_argument(
        "--hidden", type=int, default=512, help="hidden width H of the expert / MLP layers and the LSTM state"
    )
    g.add_argument("--gating-hidden", type=int, default=128, help="hidden width of the gating network (moe)")
    g.add_argument("--dropout", type=float, default=0.3, help="dropout rate before every layer")
    g.add_argument("--window", type=int, default=16, help="consecutive frames per training sequence (lstm)")
    g.add_argument("--epochs", type=int, default=30, help="passes over the training rows")
    g.add_argument("--batch", type=int, default=256, help="rows per optimiser step, summed over all processes")
    g.add_argument("--lr", type=float, default=1e-4, help="peak learning rate of each cosine cycle")
    g.add_argument(
        "--weight-decay", type=float, default=2.5e-3, help="AdamW weight decay (torch convention: scaled by the lr)"
    )
    g.add_argument(
        "--restart-period", type=int, default=10, help="epochs in the first cosine cycle (warm restart after it)"
    )
    g.add_argument("--restart-mult", type=int, default=2, help="each following cycle is this many times longer")
    g.add_argument("--seed", type=int, default=0, help="seed of initialisation, shuffling, dropout and subsetting")
    g.add_argument(
        "--val-fraction",
        type=float,
        default=0.08,
        help="share of source clips held out for validation (chosen by a hash of the clip's file; mirrors go along)",
    )
    g.add_argument(
        "--max-samples", type=int, help="train on at most this many rows (windows for lstm), a fixed random subset"
    )
    g.add_argument(
        "--subset", type=float, help="train on this fraction of the rows (windows for lstm), a fixed random subset"
    )
    g.add_argument(
        "--threads", type=int, help="torch intra-op threads (default: torch's choice; cores / processes under torchrun)"
    )
    g.add_argument(
        "--balance",
        type=float,
        nargs="?",
        const=0.4,
        metavar="SHARE",
        help="sample fighting motion (punch, kick, slash, combo, counter, block, parry, dodge, fall, getup, taunt, "
        "fighting stances, standoff) at least at this share of every epoch (default share 0.4 when given): per-label "
        "weights, drawn with replacement; the weights go into config.json, the checkpoints and the sidecar",
    )
    g.add_argument(
        "--init",
        metavar="ONNX",
        help="start from an exported network (e.g. models/generator.onnx): its int8/float16/float weights dequantised "
        "into the torch model, its normalisation and sizes (--model/--experts/--hidden/--gating-hidden follow the "
        "file; --dropout is this run's); fine-tunes what ships without a float checkpoint",
    )
    g.add_argument("--resume", action="store_true", help="continue from OUT/last.pt exactly where it stopped")
    g.add_argument("--no-progress", action="store_true", help="no progress bar (one line per epoch only)")


def register(subparsers) -> None:
    """Add ``train`` and ``export`` to an argparse subparsers object."""
    train = subparsers.add_parser("train", help="train networks", description="Train a network on a built dataset.")
    tsub = train.add_subparsers(dest="what", required=True, metavar="NETWORK")
    for name in NETWORKS:
        short, desc = _TRAIN_HELP.get(
            name, (f"train the {name} network (MoE) or a baseline (MLP, LSTM)", f"Train the {name} network")
        )
        g = tsub.add_parser(
            name,
            formatter_class=HelpFormatter,
            help=short,
            description=f"{desc}: inputs and outputs normalised by the training set's mean/std, MSE loss, AdamW with "
            "cosine warm restarts, a checkpoint every epoch (last.pt) and the best by validation loss on "
            "held-out clips (best.pt). The dataset's meta.json must be for this network. "
            "Also runs under `torchrun --nproc_per_node N` (DistributedDataParallel).",
        )
        add_train_args(g)
        g.set_defaults(func=_train)

    x = subparsers.add_parser(
        "export",
        formatter_class=HelpFormatter,
        help="export a trained network to ONNX + JSON sidecar",
        description="Write a trained network (generator, locomotion) as ONNX (raw inputs in, raw outputs out: "
        "normalisation is inside the graph; MoE also outputs its gating weights) and a JSON sidecar next "
        "to it with the network's name and layouts, skeleton, sizes, training data summary, data licence "
        "and the file's sha256.",
    )
    x.add_argument("--checkpoint", required=True, help="checkpoint file or run folder (its best.pt)")
    x.add_argument("--out", default="models/generator.onnx", help="ONNX path; the sidecar goes next to it with .json")
    x.add_argument("--no-check", action="store_true", help="skip the onnxruntime-vs-torch parity check after export")
    x.add_argument(
        "--half-weights",
        action="store_true",
        help="store the weights as float16 (half the file; arithmetic stays float32)",
    )
    x.add_argument(
        "--int8",
        action="store_true",
        help="store the weight matrices as int8 (onnxruntime dynamic quantisation: a quarter of the file, "
        "about twice as fast per call), as the shipped models do",
    )
    x.add_argument(
        "--exact",
        action="store_true",
        help="with --int8: weights in the 7-bit range [-64, 64], whose integer products onnxruntime computes "
        "exactly on every x86-64 CPU (full-range int8 saturates on AVX2 without VNNI, so motion differed between "
        "CPUs); the shipped generator is exported this way",
    )
    x.add_argument(
        "--int4",
        action="store_true",
        help="store the weight matrices as 4-bit blocks of 32 with a scale each (onnxruntime MatMulNBits: an "
        "eighth of the file, faster again than int8 at batch 1-2); needs the onnx_ir package",
    )
    x.set_defaults(func=_export)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m fightdemo.nets.cli``, or ``torchrun -m fightdemo.nets.cli``) with just these
    commands."""
    parser = argparse.ArgumentParser(prog="fightdemo-nets", description="fightdemo network commands")
    register(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
