"""Synthesised fighter pairs (no paired fight mocap is reachable): kinematic replays of a strike against a defender
who stands or avoids, and the targeting network's training rows built from them.

A pair: fighter B plays a strike of the move set (cut from the clip library as the game cuts it); fighter A is placed
around B with a sampled distance, bearing and facing, stands in an idle clip and, unless it only stands, starts an
avoidance clip (dodge, block, parry) after a sampled reaction delay. Both replay their clips rigidly placed, with the
game's 16 capsules per fighter; the pair records whether the strike's limb capsules touch A during the strike's
active frames (where, first frame) or by how much they miss (the smallest clearance). Every pair has a mirrored copy
(both clips mirrored, the placement reflected). A seeded share of the strikes is held out: no pair uses them, and the
evaluation (``fightdemo eval modules``) measures on them.

Rows (in the spaces the runtime builds them in, :mod:`fightdemo.game.pairspace`; the avoidance network's rows are
searched per situation instead, :mod:`fightdemo.game.escape_search`):

- targeting, from the pairs in which the strike landed, every frame of the strike: the strike's series and A (its
  key joints and root) in B's root space -> the strike's series in T_B^A, as the correction to the clip's series
  carried rigidly into T_B^A (:func:`~fightdemo.game.pairspace.rigid_in_redirected_space`; the runtime adds it
  back); two more copies move A round B and nearer or farther (the strike's T_B^A series stays that of the
  placement where it landed), so the network learns to turn a strike onto an opponent who is not where the clip's
  strike goes.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.control.attacks import Strike, find_strikes
from fightdemo.control.clipdb import build_clipdb
from fightdemo.features import FUTURE_SAMPLES, KEY_INDEX, OFFSETS, PRESENT, Frames, control_series, mirror
from fightdemo.features import world_frames as motion_frames
from fightdemo.game import colliders
from fightdemo.game.combat import ACTIVE
from fightdemo.game.fighter import REACH
from fightdemo.game.pairspace import (
    carry,
    opponent_root,
    redirected_space,
    relative,
    rigid_in_redirected_space,
    rotate_y,
    targeting_input,
)
from fightdemo.game.targeting import strikes_at_an_opponent
from fightdemo.layout import FPS, NETWORKS
from fightdemo.mocap.library import load_motion, read_index

AVOID_LABELS = ("dodge", "block")
STAND_SHARE = 0.3  # of the pairs, A only stands
DISTANCE = (0.5, 0.35)  # metres: from 0.5 to the strike kind's reach + 0.35
BEARING = 0.8  # rad either side of B's facing where A stands
FACING = 0.4  # rad either side of facing B
DELAY = (0, 12)  # frames from the strike's start to the avoidance's
PERTURB = (0.5, 0.3)  # targeting copies: rad round B, metres nearer or farther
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


def _output(network: str, root: np.ndarray, keys: np.ndarray) -> np.ndarray:
    lay = NETWORKS[network].output
    y = lay.empty((len(root),))
    lay.set(y, "control_root", root)
    lay.set(y, "control_keys", keys)
    return y


def targeting_rows(
    pair: Pair, s: Strike, pb: Placed, segs: list[Placed], which: np.ndarray, rng: np.random.Generator, copies: int
) -> tuple:
    """(X, Y) of every frame of B's strike: A as placed, then ``copies - 1`` times moved round B and nearer/farther
    (the target stays the strike's T_B^A series at the placement where it landed)."""
    ts = np.arange(s.end - s.start)
    where = a_frames(segs, which)
    a_root = np.stack([segs[w].root_pos[r] for w, r in (where[t] for t in ts)])
    a_yaw = np.array([segs[w].root_yaw[r] for w, r in (where[t] for t in ts)])
    a_keys = np.stack([segs[w].positions()[r][KEY_INDEX] for w, r in (where[t] for t in ts)])
    a_vel = np.stack([segs[w].velocities()[r] for w, r in (where[t] for t in ts)])
    b_pos, b_yaw = pb.root_pos[ts], pb.root_yaw[ts]
    root, keys = _series(pb.clip, pb.idx[ts] + 1)
    t_origin, t_yaw = redirected_space(b_pos, a_root)
    yaw_bt, off_bt = relative(b_pos, b_yaw, t_origin, t_yaw)
    landed = carry(root, keys, yaw_bt, off_bt)
    xs, ys = [], []
    for c in range(copies):
        turn, push = (
            (0.0, 0.0) if c == 0 else (rng.uniform(-PERTURB[0], PERTURB[0]), rng.uniform(-PERTURB[1], PERTURB[1]))
        )
        centre = b_pos * np.array([1.0, 0.0, 1.0])
        d = a_root - centre
        u = rotate_y(d, turn)
        u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-6)
        keys_w = _move_round(a_keys, centre[:, None], turn, push * u[:, None])
        root_w = _move_round(a_root, centre, turn, push * u)
        opp_keys = rotate_y(keys_w - b_pos[:, None], -b_yaw[:, None])
        opp = opponent_root(root_w, a_yaw + turn, rotate_y(a_vel, turn), b_pos, b_yaw)
        xs.append(targeting_input(root, keys, opp_keys, opp))
        base = rigid_in_redirected_space(root, keys, b_pos, b_yaw, root_w)
        ys.append(_output("targeting", landed[0] - base[0], landed[1] - base[1]))
    return np.concatenate(xs), np.concatenate(ys)


def _move_round(p: np.ndarray, centre: np.ndarray, turn: float, push: np.ndarray) -> np.ndarray:
    """Points turned by ``turn`` about the vertical through ``centre``, then moved by ``push``."""
    return rotate_y(p - centre, turn) + centre + push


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


def sample_pairs(
    strikes: list[Strike], train: list[int], idles: list[str], avoids: list[str], count: int, rng: np.random.Generator
) -> list[Pair]:
    out = []
    for _ in range(count):
        k = train[int(rng.integers(len(train)))]
        s = strikes[k]
        stand = rng.random() < STAND_SHARE or not avoids
        out.append(
            Pair(
                strike=k,
                mirrored=False,
                avoid="" if stand else avoids[int(rng.integers(len(avoids)))],
                idle=idles[int(rng.integers(len(idles)))],
                idle_start=int(rng.integers(0, 30)),
                distance=float(rng.uniform(DISTANCE[0], REACH[s.kind] + DISTANCE[1])),
                bearing=float(rng.uniform(-BEARING, BEARING)),
                facing=float(rng.uniform(-FACING, FACING)),
                delay=int(rng.integers(DELAY[0], DELAY[1] + 1)),
            )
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


def synthesise(
    library: str | Path,
    out: str | Path,
    count: int = 4000,
    seed: int = 0,
    hold_out: float = 0.2,
    mirrored: bool = True,
    targeting_copies: int = 3,
    progress: bool = True,
) -> dict:
    """Sample ``count`` pairs (plus their mirrored copies), replay them, write pairs.json and the targeting dataset
    under ``out``; returns the summary."""
    t_start = time.time()
    out = Path(out)
    db = build_clipdb(library)
    strikes = strikes_at_an_opponent(db, find_strikes(db))
    if not strikes:
        raise PairsError(f"{library}: no strikes in the clip library")
    held = held_out(strikes, hold_out, seed)
    train = [k for k, s in enumerate(strikes) if strike_id(s) not in held]
    if not train:
        raise PairsError(f"{library}: every strike is held out (--hold-out {hold_out})")
    idles = sorted({c["name"] for c in db.clips if c["label"] == "idle"})
    avoids = sorted({c["name"] for c in db.clips if c["label"] in AVOID_LABELS})
    if not idles:
        raise PairsError(f"{library}: no idle clips for the defender to stand in")
    names = {db.clips[s.clip]["name"] for s in strikes} | set(idles) | set(avoids)
    clips = load_clips(library, names, mirrored)
    rng = np.random.default_rng(seed)
    pairs = sample_pairs(strikes, train, idles, avoids, count, rng)
    writers = {"targeting": _Writer("targeting")}
    done: list[Pair] = []
    variants = (False, True) if mirrored else (False,)
    for n, base in enumerate(tqdm(pairs, desc="pairs", unit="pair", disable=not progress)):
        for is_mirror in variants:
            s0 = strikes[base.strike]
            s = Strike(
                s0.clip,
                s0.start,
                s0.peak,
                s0.end,
                _MIRROR_LIMB[s0.limb] if is_mirror else s0.limb,
                s0.kind,
                s0.speed,
                s0.name,
                s0.button,
                s0.origin,
            )
            p = _with(base, mirrored=is_mirror)
            if is_mirror:
                p = _with(p, bearing=-p.bearing, facing=-p.facing)
            b = clips[(s.name, is_mirror)]
            idle = clips[(p.idle, is_mirror)]
            avoid = clips[(p.avoid, is_mirror)] if p.avoid else None
            pb, segs, which = replay(p, s, b, idle, avoid)
            p = outcome(p, s, pb, segs, which)
            done.append(p)
            name, group = f"pair{n}{'_mirror' if is_mirror else ''}", s.name
            if p.landed:
                writers["targeting"].add(
                    *targeting_rows(p, s, pb, segs, which, rng, targeting_copies), name, group, s.kind, is_mirror
                )
    summary = pair_summary(done, strikes, held)
    summary |= {
        "seed": seed,
        "count": count,
        "hold_out": hold_out,
        "mirrored": mirrored,
        "library": str(library),
        "targeting_copies": targeting_copies,
    }
    out.mkdir(parents=True, exist_ok=True)
    metas = {n: w.write(out / n, {"pairs_summary": summary}) for n, w in writers.items()}
    summary["rows"] = {n: m["summary"]["rows"] if m else 0 for n, m in metas.items()}
    summary["seconds"] = round(time.time() - t_start, 1)
    (out / "pairs.json").write_text(
        json.dumps({"summary": summary, "held_out": sorted(held), "pairs": [p.__dict__ for p in done]}, indent=0)
    )
    return summary


def pair_summary(pairs: list[Pair], strikes: list[Strike], held: set[str]) -> dict:
    """Counts of pairs per strike kind, defender behaviour and outcome, and the held-out strikes."""
    table: dict[str, dict[str, int]] = {}
    for p in pairs:
        kind = strikes[p.strike].kind
        who = "stand" if not p.avoid else "avoid"
        row = table.setdefault(f"{kind}/{who}", {"pairs": 0, "landed": 0, "missed": 0})
        row["pairs"] += 1
        row["landed" if p.landed else "missed"] += 1
    kinds = sorted({s.kind for s in strikes})
    return {
        "pairs": len(pairs),
        "table": table,
        "strikes": {k: sum(s.kind == k for s in strikes) for k in kinds},
        "held_out_strikes": {k: sum(s.kind == k and strike_id(s) in held for s in strikes) for k in kinds},
    }
