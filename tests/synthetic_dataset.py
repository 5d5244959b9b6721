"""A tiny generator dataset in the format `fightdemo data build` writes, driven by smooth sinusoids.

Each clip is a latent oscillator s_t (sin/cos at a few clip-specific frequencies); poses and control
series are fixed linear maps of it, so X[i].pose equals Y[i-1].pose (autoregression is consistent)
and a small network can fit the mapping.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fightdemo.layout import GENERATOR_INPUT as GI
from fightdemo.layout import GENERATOR_OUTPUT as GO

LABELS = ["walk", "run", "punch", "kick", "idle"]


def make_dataset(root: str | Path, clips: int = 8, frames: int = 90, seed: int = 0, mirror: bool = True) -> Path:
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    lat = 8
    ctrl_size = GI.part("control_root").size + GI.part("control_keys").size
    A_ctrl = rng.normal(0, 0.3, (2 * lat, ctrl_size))
    A_pose = rng.normal(0, 0.1, (2 * lat, GO.part("pose").size))
    A_gate = rng.normal(0, 0.5, (2 * lat, GI.part("gating").size))
    A_rest = rng.normal(0, 0.2, (2 * lat, GO.part("contacts").size + GO.part("root_update").size))
    base_pose = rng.normal(0, 0.3, GO.part("pose").size)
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
        pose = base_pose + s @ A_pose  # P_t
        x = np.zeros((frames, GI.size), np.float32)
        y = np.zeros((frames, GO.size), np.float32)
        ctrl = s @ A_ctrl
        GI.set(x, "control_root", ctrl[1:frames + 1, :GI.part("control_root").size])
        GI.set(x, "control_keys", ctrl[1:frames + 1, GI.part("control_root").size:])
        GI.set(x, "pose", pose[:frames])
        GI.set(x, "gating", np.abs(s[1:frames + 1] @ A_gate))
        GO.set(y, "pose", pose[1:frames + 1])
        rest = s[1:frames + 1] @ A_rest
        GO.set(y, "contacts", (rest[:, :GO.part("contacts").size] > 0).astype(np.float32))
        GO.set(y, "root_update", rest[:, GO.part("contacts").size:])
        X.append(x)
        Y.append(y)
        label = LABELS[c % len(LABELS)]
        name = f"clip{c:02d}_{label}" + ("_mirror" if mir else "")
        meta_clips.append({"name": name, "path": f"synthetic/clip{c:02d}.bvh", "source": "synthetic", "label": label, "style": None,
                           "start": start, "rows": frames, "mirrored": mir})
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
    meta = {"version": 1, "fps": 30, "layouts": {"input": GI.to_json(), "output": GO.to_json()}, "labels": LABELS,
            "clips": meta_clips, "summary": {"clips": len(meta_clips), "rows": start, "sources": {"synthetic": len(meta_clips)}}}
    (root / "meta.json").write_text(json.dumps(meta))
    return root
