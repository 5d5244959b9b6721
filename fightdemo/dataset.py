"""The generator's training dataset: memory-mappable .npy arrays plus meta.json (layouts, clips, summary)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.control.locomotion_data import LABELS as LOCOMOTION_LABELS
from fightdemo.control.locomotion_data import locomotion_pairs
from fightdemo.features import generator_pairs, mirror
from fightdemo.layout import FPS, NETWORKS, Layout
from fightdemo.mocap.library import load_motion, read_index
from fightdemo.mocap.motion import Motion

META = "meta.json"
PAIRS = {"generator": generator_pairs, "locomotion": locomotion_pairs}
DEFAULT_LABELS = {"generator": None, "locomotion": LOCOMOTION_LABELS}


def _summary(clips: list[dict], labels: list[str], seconds: float) -> dict:
    rows = sum(c["rows"] for c in clips)
    per_label = {lab: sum(c["rows"] for c in clips if c["label"] == lab) for lab in labels}
    per_source: dict[str, int] = {}
    for c in clips:
        per_source[c["source"]] = per_source.get(c["source"], 0) + c["rows"]
    originals = [c for c in clips if not c["mirrored"]]
    return {
        "rows": rows,
        "clips": len(originals),
        "frames_original": sum(c["rows"] + 1 for c in originals),
        "hours_original": round(sum(c["rows"] + 1 for c in originals) / FPS / 3600, 3),
        "mirrored": any(c["mirrored"] for c in clips),
        "rows_per_label": per_label,
        "rows_per_source": per_source,
        "build_seconds": round(seconds, 1),
    }


def build_dataset(
    library: str | Path,
    out: str | Path,
    mirrored: bool = True,
    sources: list[str] | None = None,
    progress: bool = True,
    network: str = "generator",
    labels: list[str] | None = None,
) -> dict:
    """Write X.npy, Y.npy, clip/frame/label/mirrored.npy, norm.npz and meta.json to ``out``; returns meta.

    ``network`` picks the training pairs (the generator's, or the locomotion module's); ``labels``
    keeps only clips with these labels (default: all for the generator, locomotion labels otherwise).
    """
    t0 = time.time()
    if network not in PAIRS:
        raise ValueError(f"unknown network {network!r} (known: {', '.join(PAIRS)})")
    net, pairs = NETWORKS[network], PAIRS[network]
    keep = labels or DEFAULT_LABELS[network]
    entries = [
        e
        for e in read_index(library)
        if (not sources or e["source"] in sources) and (not keep or e.get("label") in keep)
    ]
    entries = [e for e in entries if e["frames"] >= 2]
    if not entries:
        raise ValueError(
            f"{library}: no clips to build from"
            + (f" for sources {sources}" if sources else "")
            + (f" with labels {list(keep)}" if keep else "")
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    copies = 2 if mirrored else 1
    n = sum(e["frames"] - 1 for e in entries) * copies
    x = np.lib.format.open_memmap(out / "X.npy", mode="w+", dtype=np.float32, shape=(n, net.input.size))
    y = np.lib.format.open_memmap(out / "Y.npy", mode="w+", dtype=np.float32, shape=(n, net.output.size))
    clip_ids = np.zeros(n, np.int32)
    frame_ids = np.zeros(n, np.int32)
    label_ids = np.zeros(n, np.int16)
    mirror_flags = np.zeros(n, np.uint8)
    labels = sorted({e.get("label", "other") for e in entries})
    sums = {k: np.zeros(s) for k, s in (("x", net.input.size), ("y", net.output.size))}
    sq = {k: np.zeros_like(v) for k, v in sums.items()}
    clips: list[dict] = []
    row = 0
    for e in tqdm(entries, desc="build", unit="clip", disable=not progress):
        base = load_motion(library, e)
        variants: list[tuple[Motion, bool]] = [(base, False)] + ([(mirror(base), True)] if mirrored else [])
        for motion, is_mirror in variants:
            xi, yi = pairs(motion)
            k = len(xi)
            sl = slice(row, row + k)
            x[sl], y[sl] = xi, yi
            clip_ids[sl] = len(clips)
            frame_ids[sl] = np.arange(k)
            label_ids[sl] = labels.index(e.get("label", "other"))
            mirror_flags[sl] = is_mirror
            for key, arr in (("x", xi), ("y", yi)):
                sums[key] += arr.sum(0, dtype=np.float64)
                sq[key] += np.square(arr, dtype=np.float64).sum(0)
            clips.append(
                {
                    "name": motion.name,
                    "path": e["path"],
                    "source": e["source"],
                    "label": e.get("label", "other"),
                    "style": e.get("style"),
                    "start": row,
                    "rows": k,
                    "mirrored": is_mirror,
                }
            )
            row += k
    x.flush()
    y.flush()
    for name, arr in (("clip", clip_ids), ("frame", frame_ids), ("label", label_ids), ("mirrored", mirror_flags)):
        np.save(out / f"{name}.npy", arr)
    mean = {k: sums[k] / n for k in sums}
    std = {k: np.sqrt(np.maximum(sq[k] / n - mean[k] ** 2, 0.0)) for k in sums}
    np.savez(out / "norm.npz", x_mean=mean["x"], x_std=std["x"], y_mean=mean["y"], y_std=std["y"])
    meta = {
        "version": 1,
        "network": network,
        "fps": FPS,
        "layouts": {"input": net.input.to_json(), "output": net.output.to_json()},
        "labels": labels,
        "clips": clips,
        "library": str(library),
        "summary": _summary(clips, labels, time.time() - t0),
    }
    (out / META).write_text(json.dumps(meta, indent=1))
    return meta


def load_meta(folder: str | Path) -> dict:
    path = Path(folder) / META
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: not a dataset (no {META}); make one with 'fightdemo data build'")
    return json.loads(path.read_text())


def dataset_stats(folder: str | Path) -> str:
    """A readable report: size, hours, per-label and per-source counts, mean/std per layout part."""
    folder = Path(folder)
    meta = load_meta(folder)
    s = meta["summary"]
    norm = np.load(folder / "norm.npz")
    size = sum(p.stat().st_size for p in folder.iterdir() if p.is_file())
    lines = [
        f"dataset {folder}",
        f"  rows {s['rows']:,} ({'with' if s['mirrored'] else 'without'} mirrored copies), "
        f"{s['clips']} clips, {s['frames_original']:,} original frames = {s['hours_original']:.2f} h at {meta['fps']} "
        "fps",
        f"  on disk {size / 2**20:,.0f} MiB",
        "  rows per label:",
    ]
    lines += [f"    {k:<12} {v:>9,}" for k, v in sorted(s["rows_per_label"].items(), key=lambda kv: -kv[1])]
    lines += ["  rows per source:"] + [f"    {k:<12} {v:>9,}" for k, v in s["rows_per_source"].items()]
    for key, lay in (
        ("x", Layout.from_json(meta["layouts"]["input"])),
        ("y", Layout.from_json(meta["layouts"]["output"])),
    ):
        lines.append(f"  {lay.name}: mean |mean| / mean std per part")
        for p in lay.parts:
            m, sd = norm[f"{key}_mean"][p.slice], norm[f"{key}_std"][p.slice]
            lines.append(f"    {p.name:<14} {np.abs(m).mean():8.4f} / {sd.mean():8.4f}")
    return "\n".join(lines)
