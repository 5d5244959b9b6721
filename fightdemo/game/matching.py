"""Motion matching over frames of reference clips: per-frame features, a weighted nearest-frame query, and clip
playback.

Features of frame i look ahead ``horizon`` frames in the root space of frame i: the root's horizontal
displacement (x, z), the head's height change, and the head height itself. A query is the same vector;
the best frame minimises the weighted squared distance (one vectorised pass over all frames).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo import kernels, quat
from fightdemo.control.clipdb import ClipDB
from fightdemo.layering import Series
from fightdemo.layout import JOINT_FIELDS, ROOT_FIELDS
from fightdemo.skeleton import KEY_JOINTS

HEAD = KEY_JOINTS.index("Head")


@dataclass(frozen=True)
class Play:
    """A clip being played from ``frame`` until ``end`` (exclusive), one frame per step.

    ``turn`` (rad, about +Y) bends the clip's path: its root trajectory is turned by this angle about the fighter's
    root, and the key joints move with it, while every facing stays the clip's. A stumble whose clip steps left
    then goes the way the fighter was hit, facing where it faced."""

    clip: int
    frame: int
    end: int
    kind: str = ""  # what the game plays it as (dodge, block, stumble, fall, getup)
    turn: float = 0.0

    @property
    def done(self) -> bool:
        return self.frame >= self.end - 1

    def advance(self) -> Play:
        return Play(self.clip, self.frame + 1, self.end, self.kind, self.turn)

    def series(self, db: ClipDB) -> Series:
        root, keys = db.future(self.clip, self.frame + 1)
        return Series(*bend_path(root, keys, self.turn)) if self.turn else Series(root, keys)


_PX, _PZ = ROOT_FIELDS.index("px"), ROOT_FIELDS.index("pz")
_VX, _VZ = ROOT_FIELDS.index("vx"), ROOT_FIELDS.index("vz")
_KEY_POS_XZ = [JOINT_FIELDS.index("px"), JOINT_FIELDS.index("pz")]
_KEY_VEL_XZ = [JOINT_FIELDS.index("vx"), JOINT_FIELDS.index("vz")]


def bend_path(root: np.ndarray, keys: np.ndarray, turn: float) -> tuple[np.ndarray, np.ndarray]:
    """A future series (root (7, 8), keys (7, 11, 12)) whose root positions and velocities are turned by ``turn``
    about the present root (heading x towards z grows with ``turn``); each sample's key joints are carried along by
    the root's shift (positions) and velocity change, their axes and the root's facing left as they were. Compiled
    on float64 copies (:func:`fightdemo.kernels.series.bend_series`); :func:`bend_path_numpy` is its reference."""
    out, keys = root.astype(float, order="C"), keys.astype(float, order="C")
    kernels.series.bend_series(out, keys, float(np.cos(turn)), float(np.sin(turn)), _PX, _PZ, _VX, _VZ, *_KEY_XZ)
    return out, keys


_KEY_XZ = (*_KEY_POS_XZ, *_KEY_VEL_XZ)


def bend_path_numpy(root: np.ndarray, keys: np.ndarray, turn: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bend_path` in numpy (the reference of the compiled bend)."""
    c, s = np.cos(turn), np.sin(turn)
    root, keys = root.astype(float), keys.astype(float)
    out = root.copy()
    for ix, iz in ((_PX, _PZ), (_VX, _VZ)):
        x, z = root[:, ix], root[:, iz]
        out[:, ix], out[:, iz] = c * x + s * z, c * z - s * x
    shift = np.stack([out[:, _PX] - root[:, _PX], out[:, _PZ] - root[:, _PZ]], axis=-1)
    dvel = np.stack([out[:, _VX] - root[:, _VX], out[:, _VZ] - root[:, _VZ]], axis=-1)
    keys[:, :, _KEY_POS_XZ] += shift[:, None]
    keys[:, :, _KEY_VEL_XZ] += dvel[:, None]
    return out, keys


@dataclass
class FrameDB:
    """Candidate frames (clip, frame, end) and their features (N, 4)."""

    rows: np.ndarray  # (N, 3) int: clip, frame, end of the window to play
    features: np.ndarray  # (N, 4)
    kinds: list[str]  # per row

    def query(self, q: np.ndarray, weights: np.ndarray) -> int:
        """Index of the best row for query ``q`` (4,) with per-feature ``weights``."""
        return int(np.argmin(np.sum(weights * (self.features - q) ** 2, axis=1)))

    def play(self, i: int) -> Play:
        c, f, e = (int(v) for v in self.rows[i])
        return Play(c, f, e, self.kinds[i])


def frame_features(db: ClipDB, clip: int, frames: np.ndarray, horizon: int) -> np.ndarray:
    """Features (len(frames), 4) of clip frames: root displacement over ``horizon`` frames, head drop, head height."""
    f = db.frames_of(clip)
    later = np.minimum(frames + horizon, f.frames - 1)
    inv = quat.inv(f.root.rot[frames])
    d = quat.rotate(inv, f.root.pos[later] - f.root.pos[frames])
    head = f.pos[:, HEAD, 1]
    drop = head[frames] - np.array([head[a : b + 1].min() for a, b in zip(frames, later, strict=True)])
    return np.stack([d[:, 0], d[:, 2], drop, head[frames]], axis=1)


def build_framedb(db: ClipDB, entries: list[tuple[int, np.ndarray, int, str]], horizon: int) -> FrameDB:
    """Rows from (clip, start frames, window length, kind) entries; a window ends at the clip's end at the latest."""
    rows, feats, kinds = [], [], []
    for clip, starts, length, kind in entries:
        n = db.clips[clip]["frames"]
        starts = starts[starts < n - 2]
        if not len(starts):
            continue
        feats.append(frame_features(db, clip, starts, horizon))
        rows.append(np.stack([np.full(len(starts), clip), starts, np.minimum(starts + length, n)], axis=1))
        kinds += [kind] * len(starts)
    if not rows:
        raise ValueError("no clip frames to match against")
    return FrameDB(np.concatenate(rows).astype(int), np.concatenate(feats), kinds)
