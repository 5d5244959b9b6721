"""Importing BVH files and folders into a clip library: one .npz per clip on the canonical skeleton, 30 Hz.

A bad file is reported with its reason and skipped; the rest import.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo import interrupt
from fightdemo.layout import FPS
from fightdemo.mocap.bvh import BvhError, read_bvh
from fightdemo.mocap.labels import label_for
from fightdemo.mocap.motion import Motion, resample
from fightdemo.mocap.retarget import SkeletonMap, builtin_maps, detect_map, load_map, retarget

INDEX = "index.json"
MAX_RESAMPLE = 10  # a clip may grow at most this many times in frames when resampled to 30 Hz
_ENTRY_KEYS = ("key", "name", "path", "source", "fps", "frames", "source_sha256")  # the rest of an entry is info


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
    n_out = int(np.floor((bvh.frames - 1) * bvh.frame_time * fps + 1e-6)) + 1
    if n_out > MAX_RESAMPLE * bvh.frames:
        raise BvhError(
            path,
            f"Frame Time {bvh.frame_time:g} s ({bvh.fps:.3g} fps) would resample {bvh.frames:,} frames to {n_out:,} at "
            f"{fps:g} Hz, more than {MAX_RESAMPLE}x; is the Frame Time right?",
        )
    smap = smap or detect_map(bvh, builtin_maps())
    motion = resample(retarget(bvh, smap, clip_name=path.stem, source=source_of(path)), fps)
    if not (np.isfinite(motion.rotations).all() and np.isfinite(motion.hips).all()):
        raise BvhError(path, "retargeting produced non-finite values")
    label, style = label_for(path)
    motion.info.update(label=label, style=style, source_fps=round(bvh.fps, 3), source_frames=bvh.frames)
    return motion


def save_motion(folder: Path, m: Motion, key: str) -> dict:
    """Write ``key``.npz (through a temporary file, so a killed import leaves no truncated clip) and return its index
    entry."""
    path = Path(folder) / f"{key}.npz"
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, rotations=m.rotations.astype(np.float32), hips=m.hips.astype(np.float32))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return {"key": key, "name": m.name, "path": m.path, "source": m.source, "fps": m.fps, "frames": m.frames, **m.info}


def load_motion(folder: str | Path, entry: dict) -> Motion:
    data = np.load(Path(folder) / f"{entry['key']}.npz")
    info = {k: v for k, v in entry.items() if k not in _ENTRY_KEYS}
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
    return _read_index_file(folder)["clips"]


def _read_index_file(folder: str | Path) -> dict:
    path = Path(folder) / INDEX
    if not path.is_file():
        clips = len(list(Path(folder).glob("*.npz"))) if Path(folder).is_dir() else 0
        why = f" ({clips} .npz clips but no index: an import stopped before writing it)" if clips else ""
        raise FileNotFoundError(
            f"{folder}: not a clip library (no {INDEX}){why}; make one with 'fightdemo data import'"
        )
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict) or not isinstance(doc.get("clips"), list):
            raise ValueError("no 'clips' list")
    except ValueError as e:
        raise ValueError(f"{path}: not a clip library index ({e})") from None
    return doc


def library_status(folder: str | Path) -> str | None:
    """None for a finished library; for one whose import was interrupted, a line saying which clips it has."""
    doc = _read_index_file(folder)
    if doc.get("complete", True):
        return None
    clips = doc["clips"]
    sources: dict[str, int] = {}
    for e in clips:
        sources[str(e.get("source"))] = sources.get(str(e.get("source")), 0) + 1
    by = ", ".join(f"{n} {s}" for s, n in sorted(sources.items()))
    return (
        f"{folder}: the import stopped after {doc.get('done', len(clips))} of {doc.get('files', '?')} files; "
        f"the library has {len(clips)} clips ({by or 'none'}); run the same import again to finish it"
    )


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _worker_init() -> None:
    """Pool workers leave Ctrl-C to the parent (which stops them) and die with it (Linux PR_SET_PDEATHSIG)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.set_wakeup_fd(-1)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl
            os._exit(1)
    except (OSError, AttributeError):
        pass


def _work(args: tuple[str, str | None]) -> tuple[str, Motion | None, str | None, str | None]:
    """(path, clip or None, error or None, content sha256) of one file, in a worker."""
    path, map_path = args
    try:
        digest = sha256_file(path)
        return path, import_file(path, load_map(map_path) if map_path else None), None, digest
    except (BvhError, ValueError, OSError) as e:
        return path, None, str(e), None


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop the workers now (pending work cancelled), not after they finish: what an interruption needs."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(0.5)
        if p.is_alive():
            p.kill()


class _Index:
    """The library's index.json, rewritten atomically as clips arrive (at most once a second) and at the end."""

    def __init__(self, out: Path, files: list[Path], map_sha256: str | None) -> None:
        self.out, self.files, self.map_sha256 = out, [str(f) for f in files], map_sha256
        self.clips: dict[str, dict] = {}
        self.errors: dict[str, ImportError_] = {}
        self.written = 0.0

    def write(self, complete: bool = False, force: bool = True) -> None:
        if not force and time.monotonic() - self.written < 1.0:
            return
        order = {f: i for i, f in enumerate(self.files)}
        clips = [self.clips[f] for f in sorted(self.clips, key=order.__getitem__)]
        doc = {
            "version": 1,
            "fps": FPS,
            "complete": complete,
            "files": len(self.files),
            "done": len(self.clips) + len(self.errors),
            "map_sha256": self.map_sha256,
            "clips": clips,
            "errors": [self.errors[f].__dict__ for f in sorted(self.errors, key=order.__getitem__)],
        }
        _atomic_write(self.out / INDEX, json.dumps(doc, indent=1))
        self.written = time.monotonic()


def _reusable(out: Path, map_sha256: str | None) -> dict[str, dict]:
    """Entries of an earlier import into ``out`` (same map) by source path, with their .npz present."""
    try:
        doc = _read_index_file(out)
    except (FileNotFoundError, ValueError):
        return {}
    if doc.get("map_sha256") != map_sha256:
        return {}
    return {
        e["path"]: e
        for e in doc["clips"]
        if isinstance(e, dict) and "source_sha256" in e and (out / f"{e.get('key')}.npz").is_file()
    }


def import_library(
    paths: list[str | Path],
    out: str | Path,
    map_path: str | None = None,
    jobs: int | None = None,
    progress: bool = True,
) -> tuple[list[dict], list[ImportError_]]:
    """Import every BVH under ``paths`` into the library folder ``out`` (index.json + one .npz per clip).

    The index is written as clips arrive, so an interrupted import keeps what it did; run again on the same ``out``
    (and map), files whose content hash is unchanged are not imported again.
    """
    files = find_bvh(paths)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    map_sha256 = None
    if map_path:
        load_map(map_path)  # fail early on a bad map
        map_sha256 = sha256_file(map_path)
    previous = _reusable(out, map_sha256)
    index = _Index(out, files, map_sha256)
    used: set[str] = set()
    work: list[tuple[str, str | None]] = []
    for f in files:  # an earlier clip is hashed here (to reuse it); a new file in its worker
        e = previous.get(str(f))
        if e is not None and e["key"] not in used and e.get("source_sha256") == sha256_file(f):
            index.clips[str(f)] = e
            used.add(e["key"])
        else:
            work.append((str(f), map_path))
    index.write()
    interrupt.keep(
        lambda: (
            f"{len(index.clips)} clips and their index in {out} ({len(index.clips) + len(index.errors)} of "
            f"{len(files)} files done); run the same command again to continue"
        )
    )
    jobs = jobs or min(len(work), os.cpu_count() or 1) or 1
    bar = tqdm(total=len(files), initial=len(files) - len(work), desc="import", unit="file", disable=not progress)
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init) if jobs > 1 and len(work) > 1 else None
    try:
        for path, motion, err, digest in pool.map(_work, work, chunksize=1) if pool else map(_work, work):
            bar.update()
            if motion is None:
                index.errors[path] = ImportError_(path, err or "unknown error")
                bar.write(f"skipped: {err}")
                continue
            key = motion.name
            while key in used:
                key += "_"
            used.add(key)
            index.clips[path] = save_motion(out, motion, key) | {"source_sha256": digest}
            index.write(force=False)
    except BaseException:
        if pool:
            _stop_pool(pool)
            pool = None
        index.write()
        raise
    finally:
        bar.close()
        if pool:
            pool.shutdown()
    index.write(complete=True)
    order = {str(f): i for i, f in enumerate(files)}
    entries = [index.clips[f] for f in sorted(index.clips, key=order.__getitem__)]
    return entries, [index.errors[f] for f in sorted(index.errors, key=order.__getitem__)]
