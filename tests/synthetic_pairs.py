"""A tiny clip library for pair synthesis: a fast straight punch, a standing idle and a backward dodge."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from fightdemo import quat
from fightdemo.mocap.library import INDEX, save_motion
from fightdemo.mocap.motion import Motion, resample
from fightdemo.skeleton import CANONICAL
from tests.synthetic import punch_motion

FRAMES = 61


def pairs_library(folder: Path) -> Path:
    """Write the library (index.json + one .npz per clip) to ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    punch = resample(replace(punch_motion("R", seconds=4.0), fps=120.0), 30.0)  # 4 m/s at the hand: a strike
    rest = quat.identity((FRAMES, len(CANONICAL.names)))
    still = Motion("synthetic_idle", rest, np.tile([0.0, 0.9, 0.0], (FRAMES, 1)), 30.0, "synthetic")
    away = -np.minimum(np.arange(FRAMES) / 10.0, 1.0) * 0.8  # 0.8 m backwards in a third of a second
    back = np.stack([np.zeros(FRAMES), np.full(FRAMES, 0.9), away], axis=-1)
    dodge = Motion("Dodge_Backward", rest.copy(), back, 30.0, "synthetic")
    entries = [
        {**save_motion(folder, m, m.name), "label": label}
        for m, label in ((replace(punch, name="synthetic_punch"), "punch"), (still, "idle"), (dodge, "dodge"))
    ]
    (folder / INDEX).write_text(json.dumps({"clips": entries}))
    return folder


def escapes_library(folder: Path) -> Path:
    """:func:`pairs_library` plus a "block" that only stands (it never catches a strike on the arms) and a step
    clip moving 0.8 m to the side."""
    pairs_library(folder)
    rest = quat.identity((FRAMES, len(CANONICAL.names)))
    stand = Motion("Shield_BlockStill", rest, np.tile([0.0, 0.9, 0.0], (FRAMES, 1)), 30.0, "synthetic")
    aside = np.minimum(np.arange(FRAMES) / 12.0, 1.0) * 0.8
    side = Motion("WalkLeft02", rest.copy(), np.stack([aside, np.full(FRAMES, 0.9), np.zeros(FRAMES)], -1), 30.0, "s")
    index = json.loads((folder / INDEX).read_text())
    index["clips"] += [
        {**save_motion(folder, m, m.name), "label": label} for m, label in ((stand, "block"), (side, "walk"))
    ]
    (folder / INDEX).write_text(json.dumps(index))
    return folder


def train_tiny(data: Path, work: Path, network: str, epochs: int, batch: int):
    """A small mixture of experts trained on ``data`` under ``work``/run and exported to ``work``/NETWORK.onnx:
    (the training result, the loaded runtime)."""
    from fightdemo.nets.export import export_checkpoint
    from fightdemo.nets.runtime import load_model
    from fightdemo.nets.train import TrainConfig, train_network

    cfg = TrainConfig(
        data=str(data),
        out=str(work / "run"),
        experts=2,
        hidden=16,
        gating_hidden=8,
        epochs=epochs,
        batch=batch,
        lr=1e-3,
        dropout=0.0,
        val_fraction=0.0,
        progress=False,
        threads=1,
    )
    result = train_network(cfg)
    export_checkpoint(work / "run" / "best.pt", work / f"{network}.onnx")
    return result, load_model(work / f"{network}.onnx", network, threads=1)
