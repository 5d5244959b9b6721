"""Kinematic replays of a strike against a defender (no paired fight mocap is reachable), the rigid material of the
avoidance search (:mod:`fightdemo.game.escape_search`), and the dataset writer the searches share.

A pair: fighter B plays a strike of the move set (cut from the clip library as the game cuts it); fighter A is placed
around B with a distance, bearing and facing, stands in an idle clip and may start an avoidance clip after a
reaction delay. Both replay their clips rigidly placed, with the game's 16 capsules per fighter; the pair records
whether the strike's limb capsules touch A during the strike's active frames (where, first frame) or by how much they
miss (the smallest clearance). A seeded share of the strikes is held out (:func:`held_out`): no training row uses
them, and the evaluation (``fightdemo eval modules``) measures on them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fightdemo.control.attacks import Strike
from fightdemo.features import FUTURE_SAMPLES, OFFSETS, PRESENT, Frames, control_series, mirror
from fightdemo.features import world_frames as motion_frames
from fightdemo.game import colliders
from fightdemo.game.combat import ACTIVE
from fightdemo.game.pairspace import (
    rotate_y,
)
from fightdemo.layout import FPS, NETWORKS
from fightdemo.mocap.library import load_motion, read_index

_FUTURE = OFFSETS[PRESENT : PRESENT + FUTURE_SAMPLES]
_MIRROR_LIMB = {"Hand_L": "Hand_R", "Hand_R": "Hand_L", "Foot_L": "Foot_R", "Foot_R": "Foot_L", "all": "all"}


class PairsError(ValueError):
    pass


@dataclass
class Clip:
    """One clip's world-space replay material: frames (features), capsules (T, 16, 2, 3)."""

    name: str
    label: str
    frames: Frames
    capsules: np.ndarray

    @property
    def n(self) -> int:
        return self.frames.frames


def capsules_of(motion) -> np.ndarray:
    """The game's 16 capsules (T, 16, 2, 3) of every frame of a clip."""
    grot, gpos = motion.global_transforms()
    return np.stack([colliders.capsules(r, p) for r, p in zip(grot, gpos, strict=True)])


def strike_id(s: Strike) -> str:
    """A strike's name across clip databases: clip, limb, peak frame."""
    return f"{s.name}:{s.limb}:{s.peak}"


def held_out(strikes: list[Strike], share: float, seed: int) -> set[str]:
    """Ids of a seeded ``share`` of the strikes of each kind (at least one per kind with two or more)."""
    rng = np.random.default_rng(seed + 7919)
    out = set()
    for kind in sorted({s.kind for s in strikes}):
        ids = sorted(strike_id(s) for s in strikes if s.kind == kind)
        k = int(round(len(ids) * share)) if len(ids) > 1 else 0
        k = max(k, 1) if len(ids) > 1 and share > 0 else k
        out |= {ids[i] for i in rng.permutation(len(ids))[:k]}
    return out


@dataclass
class Placed:
    """A clip's frames ``idx`` (L,) rigidly placed in the pair's world: root positions, yaws, capsules."""

    clip: Clip
    idx: np.ndarray
    yaw_shift: float
    origin: np.ndarray  # clip-space anchor
    to: np.ndarray  # world point the anchor goes to

    def points(self, p: np.ndarray) -> np.ndarray:
        """Clip-space points (L, ..., 3) into the world."""
        return rotate_y(p - self.origin, self.yaw_shift) + self.to

    @property
    def root_pos(self) -> np.ndarray:
        return self.points(self.clip.frames.root.pos[self.idx])

    @property
    def root_yaw(self) -> np.ndarray:
        return self.clip.frames.root.yaw[self.idx] + self.yaw_shift

    @property
    def caps(self) -> np.ndarray:
        return self.points(self.clip.capsules[self.idx].reshape(len(self.idx), -1, 3)).reshape(len(self.idx), 16, 2, 3)

    def positions(self) -> np.ndarray:
        return self.points(self.clip.frames.pos[self.idx])

    def velocities(self) -> np.ndarray:
        return rotate_y(self.clip.frames.root_vel[self.idx], self.yaw_shift)


def place(clip: Clip, idx: np.ndarray, anchor: int, to: np.ndarray, yaw: float) -> Placed:
    """``clip``'s frames ``idx`` placed so its root at frame ``anchor`` stands at ``to`` facing ``yaw``."""
    f = clip.frames
    return Placed(clip, idx, float(yaw - f.root.yaw[anchor]), f.root.pos[anchor] * np.array([1.0, 0.0, 1.0]), to)


@dataclass
class Pair:
    strike: int  # index into the strikes
    mirrored: bool
    avoid: str  # avoidance clip name, "" standing
    idle: str
    idle_start: int
    distance: float
    bearing: float  # rad, A's direction from B's facing
    facing: float  # rad, A's facing off straight at B
    delay: int
    landed: bool = False
    land_frame: int = -1  # frames from the strike's start
    region: str = ""
    land_point: tuple = ()
    margin: float = 0.0  # metres of smallest clearance (negative: depth of the deepest overlap)


def replay(pair: Pair, s: Strike, b: Clip, idle: Clip, avoid: Clip | None) -> tuple[Placed, list[Placed], np.ndarray]:
    """B's placed strike frames, A's placed segments (idle, then avoidance) and which segment each frame is in."""
    n = s.end - s.start + 1
    pb = place(b, np.arange(s.start, s.end + 1), s.start, np.zeros(3), 0.0)
    a_pos = pair.distance * np.array([np.sin(pair.bearing), 0.0, np.cos(pair.bearing)])
    a_yaw = float(np.arctan2(-a_pos[0], -a_pos[2]) + pair.facing)
    stand = n if avoid is None else min(pair.delay, n)
    i_idx = np.minimum(pair.idle_start + np.arange(stand + 1), idle.n - 1)
    pi = place(idle, i_idx, int(i_idx[0]), a_pos, a_yaw)
    segs, which = [pi], np.zeros(n, int)
    if avoid is not None and stand < n:
        at = pi.root_pos[stand]
        pa = place(
            avoid,
            np.minimum(np.arange(n - stand), avoid.n - 1),
            0,
            at * np.array([1.0, 0.0, 1.0]),
            float(pi.root_yaw[stand]),
        )
        segs.append(pa)
        which[stand:] = 1
    return pb, segs, which


def a_frames(segs: list[Placed], which: np.ndarray) -> list[tuple[int, int]]:
    """(segment, row inside it) of A at each frame."""
    starts = [int(np.argmax(which == k)) if (which == k).any() else 0 for k in range(len(segs))]
    return [(int(w), t - starts[w]) for t, w in enumerate(which)]


def outcome(pair: Pair, s: Strike, pb: Placed, segs: list[Placed], which: np.ndarray) -> Pair:
    """Whether and where B's strike touches A in its active frames, or its smallest clearance."""
    rows = colliders.STRIKING_INDEX[s.limb]
    t0, t1 = max(s.peak - s.start + ACTIVE[0], 0), min(s.peak - s.start + ACTIVE[1], s.end - s.start)
    caps_b = pb.caps
    caps_a = [g.caps for g in segs]
    where = a_frames(segs, which)
    best, first = np.inf, None
    radii = colliders.RADII[rows][:, None] + colliders.RADII[None, :]
    for t in range(t0, t1 + 1):
        w, r = where[t]
        clearance = colliders.segment_distances(caps_b[t, rows], caps_a[w][r]) - radii
        m = float(clearance.min())
        if m < 0 and first is None:
            i, j = np.unravel_index(int(np.argmin(clearance)), clearance.shape)
            first = (t, colliders.REGIONS[colliders.REGION[j]], tuple(np.round(caps_b[t, rows[i], 1], 4).tolist()))
        best = min(best, m)
    if first is None:
        return _with(pair, margin=best)
    return _with(pair, landed=True, land_frame=first[0], region=first[1], land_point=first[2], margin=best)


def _with(p: Pair, **kw) -> Pair:
    return Pair(**{**p.__dict__, **kw})


def _series(clip: Clip, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Future series (N, 7, 8), (N, 7, 11, 12) at clip frames ``at``, each in its own root space."""
    at = np.minimum(at, clip.n - 1)
    return control_series(clip.frames, at, at, offsets=_FUTURE)


def load_clips(library: str | Path, names: set[str], mirrored: bool) -> dict[tuple[str, bool], Clip]:
    """The library's clips called ``names`` (and their mirrored copies) as replay material."""
    out = {}
    for e in read_index(library):
        if e["name"] not in names:
            continue
        m = load_motion(library, e)
        for is_mirror, motion in [(False, m)] + ([(True, mirror(m))] if mirrored else []):
            out[(e["name"], is_mirror)] = Clip(
                e["name"], e.get("label", ""), motion_frames(motion), capsules_of(motion)
            )
    return out


class _Writer:
    """Rows of one network's dataset, grouped per pair (the trainer splits validation by the strike's clip)."""

    def __init__(self, network: str):
        self.network, self.xs, self.ys, self.groups, self.rows = network, [], [], [], 0

    def add(self, x: np.ndarray, y: np.ndarray, name: str, group: str, label: str, mirrored: bool) -> None:
        self.xs.append(x.astype(np.float32))
        self.ys.append(y.astype(np.float32))
        self.groups.append(
            {
                "name": name,
                "path": group,
                "source": "pairs",
                "label": label,
                "start": self.rows,
                "rows": len(x),
                "mirrored": mirrored,
            }
        )
        self.rows += len(x)

    def write(self, out: Path, summary: dict) -> dict | None:
        """Write X.npy, Y.npy and meta.json; None (nothing written) when no pair gave rows."""
        net = NETWORKS[self.network]
        if not self.xs:
            return None
        out.mkdir(parents=True, exist_ok=True)
        x, y = np.concatenate(self.xs), np.concatenate(self.ys)
        np.save(out / "X.npy", x)
        np.save(out / "Y.npy", y)
        labels = sorted({g["label"] for g in self.groups})
        meta = {
            "version": 1,
            "network": self.network,
            "fps": FPS,
            "layouts": {"input": net.input.to_json(), "output": net.output.to_json()},
            "labels": labels,
            "clips": self.groups,
            "summary": {
                "rows": len(x),
                "pairs": len({g["name"] for g in self.groups}),
                "rows_per_label": {lab: sum(g["rows"] for g in self.groups if g["label"] == lab) for lab in labels},
                **summary,
            },
        }
        (out / "meta.json").write_text(json.dumps(meta, indent=1))
        return meta
