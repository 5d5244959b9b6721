"""Reading a network's dataset (what ``fightdemo data build`` writes) for training and evaluation.

``meta.json`` names the network the rows are for (``"network"``, one of ``fightdemo.layout.NETWORKS``;
absent means ``"generator"``, as in datasets built before there were several networks) and its
layouts, which must equal that network's layouts in this code.

X.npy/Y.npy are opened as memmaps; batches are gathered from them by sorted row indices, so a
dataset larger than RAM trains without ever being loaded whole.
"""

from __future__ import annotations

import hashlib
import json
import queue
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fightdemo.layout import DEFAULT_NETWORK, NETWORKS, Network, layout_mismatch
from fightdemo.layout import get_network as layout_network


class DataError(ValueError):
    pass


def get_network(name: str) -> Network:
    """:func:`fightdemo.layout.get_network`, its error as a :class:`DataError` (a dataset's mistake)."""
    try:
        return layout_network(name)
    except ValueError as e:
        raise DataError(str(e)) from None


@dataclass
class NetworkData:
    root: Path
    X: np.ndarray  # (N, input size) float32 memmap
    Y: np.ndarray  # (N, output size) float32 memmap
    meta: dict
    network: Network = NETWORKS[DEFAULT_NETWORK]

    @property
    def clips(self) -> list[dict]:
        return self.meta["clips"]

    @property
    def fps(self) -> int:
        return int(self.meta.get("fps", 30))

    def clip_index(self, name: str) -> int:
        for i, c in enumerate(self.clips):
            if c["name"] == name:
                return i
        raise KeyError(f"no clip named {name!r} in {self.root}")


GeneratorData = NetworkData  # the name from when every dataset was the generator's


def dataset_network(meta: dict) -> str:
    """Name of the network a dataset's meta.json is for (absent: the generator)."""
    return meta.get("network") or DEFAULT_NETWORK


def open_dataset(path: str | Path, network: str | None = None) -> NetworkData:
    """Open X/Y as memmaps and read meta.json; refuse a dataset whose layouts differ from its network's in this code.

    With ``network``, also refuse a dataset built for another network.
    """
    root = Path(path)
    for f in ("X.npy", "Y.npy", "meta.json"):
        if not (root / f).exists():
            raise DataError(f"{root}: missing {f} (build the dataset with `fightdemo data build`)")
    meta = json.loads((root / "meta.json").read_text())
    name = dataset_network(meta)
    if network is not None and name != network:
        get_network(network)
        raise DataError(f"{root}: dataset is for the {name} network, not the {network} network")
    net = get_network(name)
    for key, lay in (("input", net.input), ("output", net.output)):
        found = meta.get("layouts", {}).get(key)
        if found is None:
            raise DataError(f"{root}/meta.json: no layouts.{key}")
        why = layout_mismatch(lay, found)
        if why:
            raise DataError(
                f"{root}: dataset layout differs from the code's {name} layout ({why}); rebuild the dataset"
            )
    X = np.load(root / "X.npy", mmap_mode="r")
    Y = np.load(root / "Y.npy", mmap_mode="r")
    if X.shape[0] != Y.shape[0] or X.shape[1] != net.input.size or Y.shape[1] != net.output.size:
        raise DataError(f"{root}: X {X.shape} / Y {Y.shape} do not match the {name} layouts")
    return NetworkData(root, X, Y, meta, net)


def clip_group(clip: dict) -> str:
    """Key shared by a clip and its mirrored copy (same source file)."""
    return str(clip.get("path") or clip["name"].removesuffix("_mirror").removesuffix("_mirrored"))


def split_clips(clips: list[dict], val_fraction: float = 0.08) -> tuple[list[int], list[int]]:
    """Deterministic split of clip indices into (train, val) by a hash of each clip's source file.

    A clip and its mirrored copy always land on the same side; with two or more source files
    at least one goes to validation.
    """
    groups: dict[str, list[int]] = {}
    for i, c in enumerate(clips):
        groups.setdefault(clip_group(c), []).append(i)
    score = {g: int.from_bytes(hashlib.sha1(g.encode()).digest()[:8], "big") / 2**64 for g in groups}
    val_groups = {g for g in groups if score[g] < val_fraction}
    if not val_groups and len(groups) > 1 and val_fraction > 0:
        val_groups = {min(groups, key=score.get)}
    train = sorted(i for g, ids in groups.items() if g not in val_groups for i in ids)
    val = sorted(i for g, ids in groups.items() if g in val_groups for i in ids)
    return train, val


def clip_rows(clips: list[dict], ids: Iterable[int]) -> np.ndarray:
    """All dataset rows of the given clips, ascending (int64)."""
    parts = [np.arange(clips[i]["start"], clips[i]["start"] + clips[i]["rows"], dtype=np.int64) for i in ids]
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def window_starts(clips: list[dict], ids: Iterable[int], window: int, offset: int = 0) -> np.ndarray:
    """First rows of non-overlapping ``window``-frame sequences inside each clip, shifted by ``offset``."""
    parts = []
    for i in ids:
        s, n = clips[i]["start"], clips[i]["rows"]
        o = offset % window if n >= window + offset % window else 0
        parts.append(np.arange(s + o, s + n - window + 1, window, dtype=np.int64))
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def subset(samples: np.ndarray, seed: int, max_samples: int | None = None, fraction: float | None = None) -> np.ndarray:
    """Deterministic random subset (kept in ascending order)."""
    n = len(samples)
    k = n
    if fraction is not None:
        k = min(k, max(1, int(round(n * fraction))))
    if max_samples is not None:
        k = min(k, max_samples)
    if k >= n:
        return samples
    pick = np.random.default_rng(seed).permutation(n)[:k]
    return samples[np.sort(pick)]


def moments(A: np.ndarray, rows: np.ndarray, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std (float32) of ``A[rows]``, read in chunks, accumulated in float64 (Chan's merge)."""
    n, mean, m2 = 0, np.zeros(A.shape[1]), np.zeros(A.shape[1])
    for i in range(0, len(rows), chunk):
        a = np.asarray(A[rows[i : i + chunk]], dtype=np.float64)
        k, mu = len(a), a.mean(0)
        d = mu - mean
        m2 += ((a - mu) ** 2).sum(0) + d * d * n * k / (n + k)
        mean += d * k / (n + k)
        n += k
    if n == 0:
        raise DataError("no rows to compute normalisation from")
    return mean.astype(np.float32), np.sqrt(m2 / n).astype(np.float32)


def gather(A: np.ndarray, idx: np.ndarray, window: int = 0) -> np.ndarray:
    """``A[idx]`` (rows) or, with ``window``, A[idx[:, None] + arange(window)] as (B, window, D)."""
    if window:
        rows = (idx[:, None] + np.arange(window)).reshape(-1)
        return np.asarray(A[rows]).reshape(len(idx), window, A.shape[1])
    return np.asarray(A[idx])


def batches(
    data: NetworkData, samples: np.ndarray, order: Iterable[int], batch: int, window: int = 0, prefetch: int = 2
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(X, Y) batches of ``samples[order]`` read on a background thread; each batch is read in sorted row order."""
    order = np.fromiter(order, dtype=np.int64)
    chunks = [np.sort(samples[order[i : i + batch]]) for i in range(0, len(order), batch)]

    def read(idx):
        return gather(data.X, idx, window), gather(data.Y, idx, window)

    if prefetch <= 0:
        for idx in chunks:
            yield read(idx)
        return
    q: queue.Queue = queue.Queue(maxsize=prefetch)
    stop = threading.Event()

    def worker():
        try:
            for idx in chunks:
                if stop.is_set():
                    return
                q.put(read(idx))
            q.put(None)
        except BaseException as e:  # hand the error to the consumer
            q.put(e)

    t = threading.Thread(target=worker, daemon=True)
    t.start()
    try:
        while True:
            item = q.get()
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while t.is_alive():
            try:
                q.get_nowait()
            except queue.Empty:
                t.join(0.01)
