"""Reference clip database: key-joint trajectories of attack, idle, avoidance and reaction clips.

Stored compactly (world-space root and the 11 key joints per frame, float32) in one .npz with a JSON
index; the future control series of any clip frame is computed on demand in that frame's root space,
which is the fighter's own root space when the clip drives the fighter.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fightdemo.features import FUTURE_SAMPLES, OFFSETS, PRESENT, Frames, Root, control_series, world_frames
from fightdemo.mocap.library import load_motion, read_index
from fightdemo.skeleton import KEY_JOINTS

DEFAULT_LABELS = ("punch", "kick", "slash", "combo", "idle", "dodge", "block", "fall", "getup", "taunt")
# Steps back and aside for the learned avoidance's escapes: the first frames of these library clips (Reallusion's
# walks and runs start from the fighting stance), stored as clips labelled "step".
STEP_CUTS = {
    "WalkBackward02": 90,
    "WalkLeft02": 90,
    "WalkRight02": 90,
    "RunBackward": 90,
    "RunLeft": 90,
    "RunRight": 90,
}
STEP_LABEL = "step"
_ARRAYS = ("root_pos", "root_rot", "root_vel", "length", "key_pos", "key_fwd", "key_up", "key_vel", "contacts")
_KEYS = np.arange(len(KEY_JOINTS))
_FUTURE = OFFSETS[PRESENT : PRESENT + FUTURE_SAMPLES]


@dataclass
class ClipDB:
    clips: list[dict]  # name, label, source, start, frames
    arrays: dict[str, np.ndarray]
    start_poses: np.ndarray  # (clips, 21, 12) each clip's first full pose in its root space, to start a fighter from
    _frames: dict[int, Frames] = field(default_factory=dict, repr=False)  # float64 views of clips already played
    _futures: dict[int, tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, repr=False
    )  # every frame's future series
    memo: dict = field(
        default_factory=dict, repr=False
    )  # values derived from the (immutable) clips by their users, e.g. strike peaks

    def find(self, label: str | None = None, name: str | None = None) -> list[int]:
        """Indices of clips with this label and/or whose name contains ``name`` (case-insensitive)."""
        return [
            k
            for k, c in enumerate(self.clips)
            if (label is None or c["label"] == label) and (name is None or name.lower() in c["name"].lower())
        ]

    def frames_of(self, k: int) -> Frames:
        if k in self._frames:
            return self._frames[k]
        c = self.clips[k]
        sl = slice(c["start"], c["start"] + c["frames"])
        a = {n: self.arrays[n][sl].astype(np.float64) for n in _ARRAYS}
        self._frames[k] = Frames(
            Root(a["root_pos"], a["root_rot"]),
            a["key_pos"],
            a["key_fwd"],
            a["key_up"],
            a["key_vel"],
            a["root_vel"],
            a["length"],
            a["contacts"].astype(bool),
        )
        return self._frames[k]

    def _compute_futures(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """All frames' future series of clip ``k`` at once (one vectorised call), float32 and read-only (shared by
        callers)."""
        f = self.frames_of(k)
        at = np.arange(f.frames)
        root, keys = (a.astype(np.float32) for a in control_series(f, at, at, key_index=_KEYS, offsets=_FUTURE))
        root.flags.writeable = keys.flags.writeable = False
        return root, keys

    def future(self, k: int, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Future control series of clip ``k`` at ``frame``: root (7, 8) and keys (7, 11, 12), in that frame's root
        space."""
        if k not in self._futures:
            self._futures[k] = self._compute_futures(k)
        root, keys = self._futures[k]
        at = min(max(frame, 0), len(root) - 1)
        return root[at], keys[at]


def precompute(db: ClipDB) -> ClipDB:
    """Compute every clip's frames and future series now (float32 series, about 4 KB per frame), so playing allocates no
    more."""
    for k in range(len(db.clips)):
        if k not in db._futures:
            db._futures[k] = db._compute_futures(k)
    return db


def _clip_arrays(motion) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """One clip's stored arrays (float32), its first full pose in its root space, and its frame count."""
    from fightdemo.features import KEY_INDEX, pose

    f = world_frames(motion)
    arrays = {
        "root_pos": f.root.pos,
        "root_rot": f.root.rot,
        "root_vel": f.root_vel,
        "length": f.length,
        "key_pos": f.pos[:, KEY_INDEX],
        "key_fwd": f.fwd[:, KEY_INDEX],
        "key_up": f.up[:, KEY_INDEX],
        "key_vel": f.vel[:, KEY_INDEX],
        "contacts": f.contacts,
    }
    return (
        {n: np.asarray(v, np.float32) for n, v in arrays.items()},
        pose(f, np.array([0]))[0].astype(np.float32),
        f.frames,
    )


def build_clipdb(library: str | Path, labels: tuple[str, ...] = DEFAULT_LABELS) -> ClipDB:
    entries = [e for e in read_index(library) if e.get("label") in labels]
    if not entries:
        raise ValueError(f"{library}: no clips labelled {', '.join(labels)}")
    parts: dict[str, list[np.ndarray]] = {n: [] for n in _ARRAYS}
    clips, start, poses = [], 0, []
    for e in entries:
        arrays, first_pose, frames = _clip_arrays(load_motion(library, e))
        poses.append(first_pose)
        for n in _ARRAYS:
            parts[n].append(arrays[n])
        clips.append({"name": e["name"], "label": e["label"], "source": e["source"], "start": start, "frames": frames})
        start += frames
    return ClipDB(clips, {n: np.concatenate(v) for n, v in parts.items()}, np.stack(poses))


def append_clip(db: ClipDB, motion, label: str) -> ClipDB:
    """A database with ``motion`` (a clip on the canonical skeleton, e.g. a designer's BVH) added as the last clip;
    the clips already there keep their indices and cached series."""
    arrays, first_pose, frames = _clip_arrays(motion)
    start = sum(c["frames"] for c in db.clips)
    clip = {"name": motion.name, "label": label, "source": motion.source, "start": start, "frames": frames}
    return ClipDB(
        [*db.clips, clip],
        {n: np.concatenate([db.arrays[n], arrays[n].astype(db.arrays[n].dtype)]) for n in _ARRAYS},
        np.concatenate([db.start_poses, first_pose[None].astype(db.start_poses.dtype)]),
        dict(db._frames),
        dict(db._futures),
        dict(db.memo),
    )


def add_steps(db: ClipDB, library: str | Path, cuts: dict[str, int] = STEP_CUTS) -> tuple[ClipDB, list[str]]:
    """``db`` with the step cuts it lacks appended (their library clips' first frames, labelled "step"), and the names
    added; the clips already there keep their indices and arrays, so the game's motion does not change."""
    have = {c["name"] for c in db.clips if c["label"] == STEP_LABEL}
    added = []
    for e in read_index(library):
        n = cuts.get(e["name"])
        if n is None or e["name"] in have:
            continue
        m = load_motion(library, e)
        db = append_clip(db, replace(m, rotations=m.rotations[:n], hips=m.hips[:n]), STEP_LABEL)
        added.append(e["name"])
        have.add(e["name"])
    return db, added


HALF = ("key_fwd", "key_up", "key_vel", "root_vel", "contacts")  # unit axes and velocities keep 3 digits in float16


def save_clipdb(db: ClipDB, path: str | Path) -> None:
    """Write the database; axes and velocities as float16 (1e-3 relative), positions as float32."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, start_poses=db.start_poses, **{n: a.astype(np.float16) if n in HALF else a for n, a in db.arrays.items()}
    )
    path.with_suffix(".json").write_text(
        json.dumps({"version": 1, "key_joints": list(KEY_JOINTS), "clips": db.clips}, indent=1)
    )


def load_clipdb(path: str | Path) -> ClipDB:
    path = Path(path)
    index = path.with_suffix(".json")
    try:
        meta = json.loads(index.read_text())
        data = np.load(path)
        arrays = {n: data[n] for n in _ARRAYS}
        start_poses = data["start_poses"].astype(np.float64)
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"{path}: not a readable clip database ({e})") from e
    if tuple(meta.get("key_joints", ())) != KEY_JOINTS:
        raise ValueError(f"{index}: key joints {meta.get('key_joints')} differ from the code's {list(KEY_JOINTS)}")
    n = sum(c["frames"] for c in meta["clips"])
    if any(len(a) != n for a in arrays.values()) or len(start_poses) != len(meta["clips"]):
        raise ValueError(f"{path}: arrays do not hold the {n} frames and {len(meta['clips'])} clips its index lists")
    return ClipDB(meta["clips"], arrays, start_poses)
