"""Importing BVH files and folders into a clip library: one .npz per clip on the canonical skeleton, 30 Hz.

A bad file is reported with its reason and skipped; the rest import.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.layout import FPS
from fightdemo.mocap.bvh import BvhError, read_bvh
from fightdemo.mocap.labels import label_for
from fightdemo.mocap.motion import Motion, resample
from fightdemo.mocap.retarget import SkeletonMap, builtin_maps, detect_map, load_map, retarget

INDEX = "index.json"


@dataclass
class ImportError_:
    path: str
    reason: str


def find_bvh(paths: list[str | Path]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(q for q in p.rglob("*") if q.suffix.lower() == ".bvh" and q.is_file())
        elif p.exists():
            out.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such file or folder")
    return out


def source_of(path: Path) -> str:
    parts = [s.lower() for s in path.parts]
    for name in ("bandai", "reallusion", "deepmimic", "cmu"):
        if any(name in s for s in parts):
            return name
    return path.parent.name


def import_file(path: str | Path, smap: SkeletonMap | None = None, fps: float = FPS) -> Motion:
    """One BVH file on the canonical skeleton at ``fps``; raises BvhError naming the file."""
    path = Path(path)
    bvh = read_bvh(path)
    if bvh.frames < 2:
        raise BvhError(path, f"too short: {bvh.frames} frame(s)")
    smap = smap or detect_map(bvh, builtin_maps())
    motion = resample(retarget(bvh, smap, clip_name=path.stem, source=source_of(path)), fps)
    if not (np.isfinite(motion.rotations).all() and np.isfinite(motion.hips).all()):
        raise BvhError(path, "retargeting produced non-finite values")
    label, style = label_for(path)
    motion.info.update(label=label, style=style, source_fps=round(bvh.fps, 3), source_frames=bvh.frames)
    return motion


def save_motion(folder: Path, m: Motion, key: str) -> dict:
    np.savez(folder / f"{key}.npz", rotations=m.rotations.astype(np.float32), hips=m.hips.astype(np.float32))
    return {"key": key, "name": m.name, "path": m.path, "source": m.source, "fps": m.fps, "frames": m.frames, **m.info}


def load_motion(folder: str | Path, entry: dict) -> Motion:
    data = np.load(Path(folder) / f"{entry['key']}.npz")
    info = {k: v for k, v in entry.items() if k not in ("key", "name", "path", "source", "fps", "frames")}
    return Motion(
        entry["name"],
        data["rotations"].astype(np.float64),
        data["hips"].astype(np.float64),
        entry["fps"],
        entry["source"],
        entry["path"],
        info,
    )


def read_index(folder: str | Path) -> list[dict]:
    path = Path(folder) / INDEX
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: not a clip library (no {INDEX}); make one with 'fightdemo data import'")
    return json.loads(path.read_text())["clips"]


def _work(args: tuple[str, str | None]) -> tuple[str, Motion | None, str | None]:
    path, map_path = args
    try:
        return path, import_file(path, load_map(map_path) if map_path else None), None
    except (BvhError, ValueError, OSError) as e:
        return path, None, str(e)


def import_library(
    paths: list[str | Path],
    out: str | Path,
    map_path: str | None = None,
    jobs: int | None = None,
    progress: bool = True,
) -> tuple[list[dict], list[ImportError_]]:
    """Import every BVH under ``paths`` into the library folder ``out`` (index.json + one .npz per clip)."""
    files = find_bvh(paths)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if map_path:
        load_map(map_path)  # fail early on a bad map
    jobs = jobs or min(len(files), os.cpu_count() or 1) or 1
    entries: list[dict] = []
    errors: list[ImportError_] = []
    used: set[str] = set()
    work = [(str(f), map_path) for f in files]
    bar = tqdm(total=len(files), desc="import", unit="file", disable=not progress)
    with ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else _Serial() as pool:
        for path, motion, err in pool.map(_work, work, chunksize=4):
            bar.update()
            if motion is None:
                errors.append(ImportError_(path, err or "unknown error"))
                bar.write(f"skipped: {err}")
                continue
            key = motion.name
            while key in used:
                key += "_"
            used.add(key)
            entries.append(save_motion(out, motion, key))
    bar.close()
    (out / INDEX).write_text(
        json.dumps({"version": 1, "fps": FPS, "clips": entries, "errors": [e.__dict__ for e in errors]}, indent=1)
    )
    return entries, errors


class _Serial:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, fn, items, chunksize=1):
        return map(fn, items)
