"""Training a network of ``fightdemo.layout.NETWORKS`` (the motion generator, the locomotion module; MoE or a
baseline): AdamW + cosine warm restarts, checkpoints, resume, DDP.

The network comes from the dataset's meta.json (``TrainConfig.network``, when set, must match it);
config.json and every checkpoint record its name.

Runs as one process, or under ``torchrun --nproc_per_node N`` (DistributedDataParallel; gloo on
CPU, nccl on CUDA). Every epoch writes ``last.pt`` (everything needed to resume bit-for-bit) and,
when the validation loss improves, ``best.pt``; only rank 0 writes.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DistributedSampler

import fightdemo
from fightdemo import interrupt
from fightdemo.layout import Network
from fightdemo.nets import data as D
from fightdemo.nets.generator import KINDS, Generator, atomic_save, checkpoint_network, generator_state


@dataclass
class TrainConfig:
    data: str
    out: str
    model: str = "moe"
    experts: int = 8
    hidden: int = 512
    gating_hidden: int = 128
    dropout: float = 0.3
    window: int = 16  # LSTM sequence length
    epochs: int = 30
    batch: int = 256  # rows per optimiser step, over all processes
    lr: float = 1e-4
    weight_decay: float = 2.5e-3
    restart_period: int = 10  # epochs of the first cosine cycle
    restart_mult: int = 2  # each cycle this many times longer
    seed: int = 0
    val_fraction: float = 0.08
    max_samples: int | None = None
    subset: float | None = None
    threads: int | None = None
    resume: bool = False
    progress: bool = True
    network: str | None = None  # a name in NETWORKS; None: the dataset's (config.json records the one trained)
    balance: float | None = None  # fighting motion's least share of each epoch's samples (None: uniform sampling)
    command: str | None = None  # the command line that started the run (recorded in the checkpoints and sidecar)
    init: str | None = None  # an exported ONNX file whose (dequantised) weights and normalisation start the run


# What the fight is made of (the list; the clip labels of fightdemo.mocap.labels): --balance samples these at
# least at its share of every epoch. Reallusion's "idle" clips are its fighting stances.
FIGHT_LABELS = (
    "punch",
    "kick",
    "slash",
    "combo",
    "counter",
    "block",
    "parry",
    "dodge",
    "fall",
    "getup",
    "taunt",
    "idle",
    "stance",
    "standoff",
)


def label_weights(rows_per_label: dict[str, int], share: float) -> dict[str, float]:
    """Sampling weight per label so that the fighting labels (:data:`FIGHT_LABELS`) make up at least ``share`` of the
    samples: fight rows weighted ``share * other / ((1 - share) * fight)``, the rest 1 (all 1 where the fight already
    has its share, or where either side has no rows)."""
    if not 0.0 < share < 1.0:
        raise ValueError(f"--balance takes a share between 0 and 1, got {share}")
    fight = sum(n for lab, n in rows_per_label.items() if lab in FIGHT_LABELS)
    other = sum(n for lab, n in rows_per_label.items() if lab not in FIGHT_LABELS)
    w = share * other / ((1.0 - share) * fight) if fight and other else 1.0
    w = max(w, 1.0)
    return {lab: (w if lab in FIGHT_LABELS else 1.0) for lab in sorted(rows_per_label)}


def balanced_order(weights: np.ndarray, seed: int, epoch: int) -> np.ndarray:
    """One epoch's sample order: ``len(weights)`` draws with replacement, each sample in proportion to its weight,
    seeded by (seed, epoch) so every process (and a resumed run) draws the same."""
    rng = np.random.default_rng([seed, epoch])
    return rng.choice(len(weights), size=len(weights), replace=True, p=weights / weights.sum())


def net_config(cfg: TrainConfig, network: Network | str | None = None) -> dict:
    """Network constructor config for ``cfg.model`` on ``network`` (default ``cfg.network``, else the generator)."""
    if not isinstance(network, Network):
        network = D.get_network(network or cfg.network or D.DEFAULT_NETWORK)
    n_in, n_out = network.input.size, network.output.size
    if cfg.model == "moe":
        g = network.input.part(network.gating)
        return {
            "n_in": n_in,
            "n_out": n_out,
            "gating_slice": [g.start, g.stop],
            "experts": cfg.experts,
            "hidden": cfg.hidden,
            "gating_hidden": cfg.gating_hidden,
            "dropout": cfg.dropout,
        }
    if cfg.model == "mlp":
        return {"n_in": n_in, "n_out": n_out, "hidden": cfg.hidden, "dropout": cfg.dropout}
    if cfg.model == "lstm":
        return {"n_in": n_in, "n_out": n_out, "hidden": cfg.hidden, "dropout": cfg.dropout, "window": cfg.window}
    raise ValueError(f"unknown model {cfg.model!r} (expected one of {KINDS})")


@dataclass
class Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0


def setup_distributed() -> Dist:
    """Join the process group when launched by torchrun (WORLD_SIZE > 1); pick CUDA when available."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank, local = int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available()
    device = torch.device(f"cuda:{local}" if cuda else "cpu")
    if cuda:
        torch.cuda.set_device(device)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if cuda else "gloo")
    return Dist(rank, world, local, device)


def make_optimizer(params, lr: float, weight_decay: float) -> torch.optim.Optimizer:
    """AdamW, the fused kernel when this torch build has it for the device."""
    params = list(params)
    try:
        return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay)


def _reduce(values: list[float], d: Dist) -> list[float]:
    if d.world == 1:
        return values
    t = torch.tensor(values, dtype=torch.float64, device=d.device)
    dist.all_reduce(t)
    return t.tolist()


class _Normalised(torch.nn.Module):
    """What DDP wraps: normalised input -> normalised output (tuple kept for the net's extras)."""

    def __init__(self, gen: Generator):
        super().__init__()
        self.gen = gen

    def forward(self, xn):
        return self.gen.forward_normalised(xn)


@torch.no_grad()
def validate(
    gen: Generator, data: D.NetworkData, samples: np.ndarray, window: int, d: Dist, batch: int = 2048
) -> float:
    """Mean squared normalised error over ``samples`` (sharded over ranks)."""
    gen.eval()
    mine = samples[d.rank :: d.world]
    per = max(1, batch // max(1, window))
    total, count = 0.0, 0.0
    for xb, yb in D.batches(data, mine, range(len(mine)), per, window):
        xb, yb = torch.from_numpy(xb).to(d.device), torch.from_numpy(yb).to(d.device)
        err = (gen.forward_normalised(gen.normalise(xb))[0] - gen.normalise_y(yb)) ** 2
        total += float(err.sum(dtype=torch.float64))
        count += err.numel()
    total, count = _reduce([total, count], d)
    gen.train()
    return total / count if count else float("nan")


def _rng_states(d: Dist) -> list:
    state = {
        "cpu": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state(d.device) if d.device.type == "cuda" else None,
    }
    if d.world == 1:
        return [state]
    out = [None] * d.world
    dist.all_gather_object(out, state)
    return out


def train_generator(cfg: TrainConfig) -> dict:
    """Train the motion generator (``cfg.network`` unset means "generator"); see :func:`train_network`."""
    return train_network(replace(cfg, network=cfg.network or "generator"))


def train_network(cfg: TrainConfig) -> dict:
    """Train one network on the dataset ``cfg.data`` into the run folder ``cfg.out``; returns a summary.

    The network is the dataset's; with ``cfg.network`` set, a dataset for another network is refused.
    """
    d = setup_distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    elif d.world > 1 and d.device.type == "cpu":
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // int(os.environ.get("LOCAL_WORLD_SIZE", d.world))))
    out = Path(cfg.out)
    data = D.open_dataset(cfg.data, cfg.network)
    network = data.network
    cfg = replace(cfg, network=network.name)
    ck = None
    if cfg.resume and (out / "last.pt").exists():
        ck = torch.load(out / "last.pt", map_location="cpu", weights_only=False)
        if checkpoint_network(ck) != network.name:
            raise D.DataError(
                f"{out}/last.pt is a {checkpoint_network(ck)} run; {cfg.data} is a {network.name} dataset"
            )
    if ck is not None:  # the run's sizes are the checkpoint's (an --init run took them from its file)
        sizes = ("model", "experts", "hidden", "gating_hidden", "dropout", "window")
        cfg = replace(cfg, **{k: v for k, v in (ck.get("train") or {}).items() if k in sizes})
    init = None
    if ck is None and cfg.init:  # the file's sizes and normalisation replace the config's and the data's
        from fightdemo.nets.onnx_init import generator_from_onnx

        init = generator_from_onnx(cfg.init, network.name)
        ic = init.config
        cfg = replace(cfg, model=init.kind, hidden=ic["hidden"])
        if init.kind == "moe":
            cfg = replace(cfg, experts=ic["experts"], gating_hidden=ic["gating_hidden"])
    clips = data.clips
    train_ids, val_ids = D.split_clips(clips, cfg.val_fraction)
    window = cfg.window if cfg.model == "lstm" else 0

    def samples_for(ids, epoch=0):
        return D.window_starts(clips, ids, window, epoch) if window else D.clip_rows(clips, ids)

    train_rows = D.clip_rows(clips, train_ids)
    val_samples = samples_for(val_ids)
    n_train = len(D.subset(samples_for(train_ids), cfg.seed, cfg.max_samples, cfg.subset))
    if n_train == 0:
        raise D.DataError(f"{cfg.data}: no training samples")
    row_label = np.empty(len(data.X), dtype=object)
    for c in clips:
        row_label[c["start"] : c["start"] + c["rows"]] = c["label"]
    weights = None
    if cfg.balance is not None:
        train_labels = row_label[train_rows]
        counts = {lab: int((train_labels == lab).sum()) for lab in sorted(set(train_labels))}
        weights = label_weights(counts, cfg.balance)

    # Normalisation from the training clips (rank 0 computes, the others receive it; a resumed run has it).
    stats = None
    if init is not None:
        stats = tuple(getattr(init, k).numpy() for k in ("x_mean", "x_std", "y_mean", "y_std"))
    elif ck is not None:
        stats = tuple(ck["model"][k].numpy() for k in ("x_mean", "x_std", "y_mean", "y_std"))
    elif d.main:
        stats = (*D.moments(data.X, train_rows), *D.moments(data.Y, train_rows))
    if d.world > 1 and ck is None and init is None:
        box = [stats]
        dist.broadcast_object_list(box, src=0)
        stats = box[0]

    torch.manual_seed(cfg.seed)
    gen = Generator(cfg.model, net_config(cfg, network), *stats, network=network.name).to(d.device)
    if init is not None:
        gen.load_state_dict(init.state_dict())
    gen.train()
    model = _Normalised(gen)
    if d.world > 1:
        model = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[d.local_rank] if d.device.type == "cuda" else None
        )
    opt = make_optimizer(gen.net.parameters(), cfg.lr, cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(opt, T_0=cfg.restart_period, T_mult=cfg.restart_mult)
    torch.manual_seed(cfg.seed * 1000 + d.rank + 1)  # dropout stream, one per rank

    start, best, history = 0, math.inf, []
    if ck is not None:
        gen.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        sched.load_state_dict(ck["scheduler"])
        start, best, history = ck["epoch"], ck["best_val"], ck["history"]
        states = ck["rng"]
        if len(states) == d.world:
            torch.set_rng_state(states[d.rank]["cpu"])
            if d.device.type == "cuda" and states[d.rank]["cuda"] is not None:
                torch.cuda.set_rng_state(states[d.rank]["cuda"], d.device)
        if d.main:
            print(f"resuming {out} at epoch {start}/{cfg.epochs} (best val {best:.5f})")
    elif d.main:
        if init is not None:
            print(f"starting from {cfg.init} (its weights dequantised, its normalisation and sizes)")
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(asdict(cfg), indent=1))
        (out / "log.jsonl").write_text("")

    per_rank = max(1, cfg.batch // d.world // max(1, window))
    dataset_info = {
        "path": str(Path(cfg.data).resolve()),
        "network": network.name,
        "fps": data.fps,
        "summary": data.meta.get("summary"),
        "train_clips": len(train_ids),
        "val_clips": [clips[i]["name"] for i in val_ids],
        "train_rows": int(len(train_rows)),
        "val_fraction": cfg.val_fraction,
        "sampling": {"balance": cfg.balance, "label_weights": weights} if weights else {"balance": None},
    }
    if d.main and weights and ck is None:
        (out / "config.json").write_text(json.dumps({**asdict(cfg), "label_weights": weights}, indent=1))
    if d.main:
        print(
            f"{network.name} {cfg.model}: {gen.sizes()['parameters']:,} parameters, {n_train:,} training "
            f"{'windows' if window else 'rows'} "
            f"from {len(train_ids)} clips, {len(val_samples):,} validation from {len(val_ids)} clips, "
            f"{d.world} process(es) on {d.device}, {torch.get_num_threads()} threads each"
        )
    t_run = time.perf_counter()
    for epoch in range(start, cfg.epochs):
        t0 = time.perf_counter()
        samples = D.subset(samples_for(train_ids, epoch), cfg.seed, cfg.max_samples, cfg.subset)
        fight_share = None
        if weights:  # weighted draws; each process takes every world-th of the same draws
            w = np.array([weights[lab] for lab in row_label[samples]], dtype=np.float64)
            order = balanced_order(w, cfg.seed, epoch)[d.rank :: d.world].tolist()
            fight_share = float(np.isin(row_label[samples[order]], FIGHT_LABELS).mean()) if order else 0.0
        else:
            sampler = DistributedSampler(
                range(len(samples)), num_replicas=d.world, rank=d.rank, shuffle=True, seed=cfg.seed
            )
            sampler.set_epoch(epoch)
            order = list(sampler)
        steps = math.ceil(len(order) / per_rank)
        bar = None
        if d.main and cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="step", dynamic_ncols=True, leave=True)
        run_loss, sum_loss, n_seen = None, 0.0, 0
        for i, (xb, yb) in enumerate(D.batches(data, samples, order, per_rank, window)):
            xb, yb = torch.from_numpy(xb).to(d.device), torch.from_numpy(yb).to(d.device)
            yn = model(gen.normalise(xb))[0]
            loss = torch.mean((yn - gen.normalise_y(yb)) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step(epoch + (i + 1) / steps)
            li = float(loss.detach())
            n_seen += len(xb) * max(1, window)
            sum_loss += li
            run_loss = li if run_loss is None else 0.98 * run_loss + 0.02 * li
            if bar is not None:
                bar.update(1)
                done = (epoch - start) + (i + 1) / steps
                eta = (time.perf_counter() - t_run) / done * (cfg.epochs - start - done)
                bar.set_postfix_str(
                    f"loss {run_loss:.4f} lr {sched.get_last_lr()[0]:.2e} total ETA {eta / 60:.1f} min", refresh=False
                )
        if bar is not None:
            bar.close()
        t_train = time.perf_counter() - t0
        train_loss = _reduce([sum_loss, float(steps)], d)
        train_loss = train_loss[0] / max(1.0, train_loss[1])
        val = validate(gen, data, val_samples, window, d) if len(val_samples) else train_loss
        rng = _rng_states(d)
        improved = val < best
        best = min(best, val)
        rec = {
            "epoch": epoch + 1,
            "train_loss": train_loss,
            "val_loss": val,
            "lr": sched.get_last_lr()[0],
            "seconds": time.perf_counter() - t0,
            "samples_per_s": n_seen * d.world / t_train,
        }
        if fight_share is not None:
            rec["fight_share"] = fight_share  # of this process's samples (the draws are shared, so about all of them)
        history.append(rec)
        if d.main:
            # one epoch's files as a unit: a signal waits until they are written (the watchdog bounds the wait)
            with interrupt.deferred():
                extra = {
                    "epoch": epoch + 1,
                    "val_loss": val,
                    "train": asdict(cfg),
                    "dataset": dataset_info,
                    "version": fightdemo.__version__,
                }
                if improved:
                    atomic_save(generator_state(gen, **extra), out / "best.pt")
                atomic_save(
                    {
                        **generator_state(gen, **extra),
                        "optimizer": opt.state_dict(),
                        "scheduler": sched.state_dict(),
                        "rng": rng,
                        "best_val": best,
                        "history": history,
                    },
                    out / "last.pt",
                )
                with open(out / "log.jsonl", "a") as f:
                    f.write(json.dumps(rec) + "\n")
                print(
                    f"epoch {epoch + 1}: train {train_loss:.5f} val {val:.5f}{' (best)' if improved else ''} "
                    f"({rec['samples_per_s']:,.0f} rows/s)",
                    flush=True,
                )
            interrupt.keep(
                f"{out / 'last.pt'}, the checkpoint of epoch {epoch + 1} of {cfg.epochs}; continue with the same "
                "command and --resume"
            )
    if d.world > 1:
        dist.barrier()
    return {"out": str(out), "best_val": best, "epochs": cfg.epochs, "history": history, "rank": d.rank}
