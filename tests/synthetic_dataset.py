"""A tiny dataset of any network in the format `fightdemo data build` writes, driven by smooth sinusoids.

Each clip is a latent oscillator s_t (sin/cos at a few clip-specific frequencies). For the generator,
poses and control series are fixed linear maps of it, so X[i].pose equals Y[i-1].pose (autoregression
is consistent); for another network every input part is a fixed map of s_t and every output part one
of s_{t+1} (phase parts are unit sin/cos pairs). Either way a small network can fit the mapping.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fightdemo.layout import GENERATOR_INPUT as GI
from fightdemo.layout import GENERATOR_OUTPUT as GO
from fightdemo.layout import NETWORKS, Network

LABELS = ["walk", "run", "punch", "kick", "idle"]


def _generator_maps(rng: np.random.Generator, lat: int) -> dict:
    ctrl_size = GI.part("control_root").size + GI.part("control_keys").size
    return {
        "ctrl": rng.normal(0, 0.3, (2 * lat, ctrl_size)),
        "pose": rng.normal(0, 0.1, (2 * lat, GO.part("pose").size)),
        "gate": rng.normal(0, 0.5, (2 * lat, GI.part("gating").size)),
        "rest": rng.normal(0, 0.2, (2 * lat, GO.part("contacts").size + GO.part("root_update").size)),
        "base_pose": rng.normal(0, 0.3, GO.part("pose").size),
    }


def _generator_rows(m: dict, s: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
    pose = m["base_pose"] + s @ m["pose"]  # P_t
    x = np.zeros((frames, GI.size), np.float32)
    y = np.zeros((frames, GO.size), np.float32)
    ctrl = s @ m["ctrl"]
    GI.set(x, "control_root", ctrl[1 : frames + 1, : GI.part("control_root").size])
    GI.set(x, "control_keys", ctrl[1 : frames + 1, GI.part("control_root").size :])
    GI.set(x, "pose", pose[:frames])
    GI.set(x, "gating", np.abs(s[1 : frames + 1] @ m["gate"]))
    GO.set(y, "pose", pose[1 : frames + 1])
    rest = s[1 : frames + 1] @ m["rest"]
    GO.set(y, "contacts", (rest[:, : GO.part("contacts").size] > 0).astype(np.float32))
    GO.set(y, "root_update", rest[:, GO.part("contacts").size :])
    return x, y


def _other_maps(rng: np.random.Generator, net: Network, lat: int) -> dict:
    return {
        (side, p.name): rng.normal(0, 0.3, (2 * lat, p.size))
        for side, lay in (("x", net.input), ("y", net.output))
        for p in lay.parts
    }


def _other_rows(net: Network, m: dict, s: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = net.input.empty((frames,)), net.output.empty((frames,))
    for side, lay, vec, lat in (("x", net.input, x, s[:frames]), ("y", net.output, y, s[1 : frames + 1])):
        for p in lay.parts:
            v = lat @ m[side, p.name]
            if p.fields == ("sin", "cos"):
                ang = v.reshape(frames, -1, 2)[..., 0]
                v = np.stack([np.sin(ang), np.cos(ang)], -1)
            lay.set(vec, p.name, v)
    return x, y


def make_dataset(
    root: str | Path, clips: int = 8, frames: int = 90, seed: int = 0, mirror: bool = True, network: str | None = None
) -> Path:
    """Write a dataset to ``root``. ``network``: a name in NETWORKS, recorded in meta.json; None: the generator
    with no "network" key, like a dataset built before there were several networks."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    net = NETWORKS[network or "generator"]
    rng = np.random.default_rng(seed)
    lat = 8
    maps = _generator_maps(rng, lat) if net.name == "generator" else _other_maps(rng, net, lat)
    X, Y, meta_clips, clip_id, frame_id, label_id, mirrored = [], [], [], [], [], [], []
    start = 0
    specs = []
    for c in range(clips):
        specs.append((c, False))
        if mirror:
            specs.append((c, True))
    for k, (c, mir) in enumerate(specs):
        crng = np.random.default_rng(seed * 100 + c)
        w = crng.uniform(0.05, 0.4, lat)
        ph = crng.uniform(0, 2 * np.pi, lat)
        t = np.arange(frames + 2)[:, None]
        s = np.concatenate([np.sin(w * t + ph), np.cos(w * t + ph)], axis=1)  # (T+2, 2 lat)
        if mir:
            s = -s
        x, y = _generator_rows(maps, s, frames) if net.name == "generator" else _other_rows(net, maps, s, frames)
        X.append(x)
        Y.append(y)
        label = LABELS[c % len(LABELS)]
        name = f"clip{c:02d}_{label}" + ("_mirror" if mir else "")
        meta_clips.append(
            {
                "name": name,
                "path": f"synthetic/clip{c:02d}.bvh",
                "source": "synthetic",
                "label": label,
                "style": None,
                "start": start,
                "rows": frames,
                "mirrored": mir,
            }
        )
        clip_id.append(np.full(frames, k, np.int32))
        frame_id.append(np.arange(frames, dtype=np.int32))
        label_id.append(np.full(frames, LABELS.index(label), np.int16))
        mirrored.append(np.full(frames, mir, np.uint8))
        start += frames
    np.save(root / "X.npy", np.concatenate(X))
    np.save(root / "Y.npy", np.concatenate(Y))
    np.save(root / "clip.npy", np.concatenate(clip_id))
    np.save(root / "frame.npy", np.concatenate(frame_id))
    np.save(root / "label.npy", np.concatenate(label_id))
    np.save(root / "mirrored.npy", np.concatenate(mirrored))
    meta = {
        "version": 1,
        "fps": 30,
        "layouts": {"input": net.input.to_json(), "output": net.output.to_json()},
        "labels": LABELS,
        "clips": meta_clips,
        "summary": {
            "clips": len(meta_clips),
            "rows": start,
            "sources": {"synthetic": len(meta_clips)},
            "rows_per_label": {lab: sum(c["rows"] for c in meta_clips if c["label"] == lab) for lab in LABELS},
        },
    }
    if network is not None:
        meta = {"network": network, **meta}
    (root / "meta.json").write_text(json.dumps(meta))
    return root
