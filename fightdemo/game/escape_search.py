"""Avoidance labels found by search: for each strike x placement x reaction delay, every escape the clip database
offers (:mod:`fightdemo.game.escapes`) replayed against the strike, scored, and the single best kept as the label.

A situation: fighter B plays a training strike (as cut from the library, or its mirror) from the origin; fighter A
stands in an idle clip where that strike lands on a defender who only stands (placements are drawn round the strike's
limb peak and kept when the rigid replay lands, as the evaluation keeps the placements where a strike lands); A
starts its escape ``delay`` frames after the strike's start (0 .. 12). Every escape is placed at A's root at that
frame, facing A's way, and replayed rigidly with the game's 16 capsules against the strike's limb capsules in its
active frames (:data:`fightdemo.game.combat.ACTIVE`).

Score of an escape (higher is better): ``escaped + margin - TRAVEL_COST * travel - SKATE_COST * skating``, where
``escaped`` is 1 when the limb never touches A or, for a block or parry, first touches A's arms (the game counts that
as blocked); ``margin`` is the smallest clearance capped at :data:`MARGIN_CAP` (a block that catches the strike
counts :data:`BLOCK_MARGIN`), ``travel`` the metres the root moves over the window and ``skating`` the clip's own foot
skating (cm/s). Ties go to the lowest slot, so the label is a function of the situation, not an average of escapes.

Rows: the avoidance network's input at the press (the strike's future series, A's pose and the limb distances, in
A's root space: the runtime's own code, :mod:`fightdemo.game.pairspace`) -> every escape's score (the network
regresses them and the game plays the best; labels.npy keeps the best slot of each row).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.control.attacks import Strike, find_strikes
from fightdemo.control.clipdb import ClipDB, build_clipdb
from fightdemo.features import KEY_INDEX, pose
from fightdemo.game import colliders
from fightdemo.game.combat import ACTIVE
from fightdemo.game.escapes import Escape, escape_candidates
from fightdemo.game.fighter import COMMIT, REACH
from fightdemo.game.pairs import (
    _MIRROR_LIMB,
    Clip,
    Pair,
    PairsError,
    _series,
    _Writer,
    held_out,
    load_clips,
    outcome,
    place,
    replay,
    strike_id,
)
from fightdemo.game.pairspace import avoidance_input, carry, relative, rotate_y
from fightdemo.game.targeting import MAX_REACH, MAX_SWING, strikes_at_an_opponent
from fightdemo.layout import ESCAPE_FLOOR, ESCAPE_SLOTS
from fightdemo.mocap.library import read_index
from fightdemo.skating import foot_skating

DELAYS = tuple(range(13))  # frames from the strike's start to the escape's
PER_STRIKE = 12  # landing placements per strike and per its mirror
TRIES = 12  # draws per placement until one lands
BEARING_SPREAD, DISTANCE_SPREAD, FACING = 0.3, (-0.35, 0.15), 0.4  # rad, metres, rad round the limb's peak
MARGIN_CAP, BLOCK_MARGIN = 0.3, 0.1  # metres
TRAVEL_COST, SKATE_COST = 0.05, 0.005  # per metre travelled, per cm/s of the clip's skating
GAME_SKATE_COST = 0.01  # per cm/s the defender skated in the game (at 0.005 the picks skated 15 % more than matching)
POSE_COST = 0.5  # per metre of mean key-joint distance from A's pose at the press to the escape's first frame
LAG = 3  # frames the generator follows a new series late: A shows the escape's frame t - delay - LAG at frame t


class Material:
    """Every escape replayed from its first frame at the origin facing +Z: capsules (C, W, 16, 2, 3) (the last
    frame held past a short clip's end), and per escape whether it blocks, its travel (m) and skating (cm/s)."""

    def __init__(self, clips: dict[tuple[str, bool], Clip], escapes: list[Escape]):
        w = max(e.end - e.frame for e in escapes)
        caps, travel, skate, roots, first = [], [], [], [], []
        for e in escapes:
            c = clips[(e.clip, False)]
            idx = np.minimum(e.frame + np.arange(w), e.end - 1)
            p = place(c, idx, e.frame, np.zeros(3), 0.0)
            caps.append(p.caps)
            roots.append(p.root_pos * np.array([1.0, 0.0, 1.0]))
            first.append(pose(c.frames, np.array([e.frame]))[0, KEY_INDEX, :3])
            root = p.root_pos[: e.end - e.frame]
            travel.append(float(np.hypot(*(root[-1] - root[0])[[0, 2]])))
            skate.append(foot_skating(p.positions()[: e.end - e.frame]) if e.end - e.frame > 1 else 0.0)
        self.caps = np.stack(caps).astype(np.float32)  # the search's distances in float32: twice as fast
        self.root = np.stack(roots)  # (C, W, 3) on the floor
        self.first_pose = np.stack(first)  # (C, 11, 3) key joints of the first frame in its root space
        self.block = np.array([e.kind == "block" for e in escapes])
        self.cost = TRAVEL_COST * np.array(travel) + SKATE_COST * np.array(skate)
        self.window = w


def _landing_placement(s: Strike, b: Clip, idle: Clip, idle_start: int, rng: np.random.Generator):
    """A placement round the strike's limb peak where it lands on A standing in ``idle``, or None after TRIES."""
    pb = place(b, np.arange(s.start, s.end + 1), s.start, np.zeros(3), 0.0)
    limb = colliders.STRIKING_INDEX[s.limb]
    tip = pb.caps[s.peak - s.start, limb[-1], 1]
    bearing0, reach = float(np.arctan2(tip[0], tip[2])), float(np.hypot(tip[0], tip[2]))
    for _ in range(TRIES):
        pair = Pair(
            strike=0,
            mirrored=False,
            avoid="",
            idle=idle.name,
            idle_start=idle_start,
            distance=float(np.clip(reach + rng.uniform(*DISTANCE_SPREAD), 0.45, REACH[s.kind] + 0.35)),
            bearing=bearing0 + float(rng.uniform(-BEARING_SPREAD, BEARING_SPREAD)),
            facing=float(rng.uniform(-FACING, FACING)),
            delay=0,
        )
        pb, segs, which = replay(pair, s, b, idle, None)
        pair = outcome(pair, s, pb, segs, which)
        if pair.landed:
            return pair, pb, segs[0]
    return None


def tracked(caps_b: np.ndarray, at: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """The strike's limb capsules (T, R, 2, 3) as the game's aim leaves them when A moved from ``at`` to each of
    ``moved`` (C, 3) by the time the aim commits: swung about B's root (at the origin) by A's change of bearing and
    pushed along it by A's change of distance, bounded as the analytic redirect bounds them -> (C, T, R, 2, 3)."""
    turn = np.arctan2(moved[:, 0], moved[:, 2]) - np.arctan2(at[0], at[2])
    turn = np.clip((turn + np.pi) % (2 * np.pi) - np.pi, -MAX_SWING, MAX_SWING)
    push = np.clip(np.hypot(moved[:, 0], moved[:, 2]) - np.hypot(at[0], at[2]), -MAX_REACH, MAX_REACH)
    heading = np.arctan2(at[0], at[2]) + turn
    shift = push[:, None] * np.stack([np.sin(heading), np.zeros_like(heading), np.cos(heading)], axis=-1)
    v = np.broadcast_to(caps_b, (len(moved), *caps_b.shape)).astype(float)
    out = rotate_y(v, turn[:, None, None, None]) + shift[:, None, None, None]
    return out.astype(np.float32)


def score_escapes(
    s: Strike,
    caps_b: np.ndarray,
    idle_caps: np.ndarray,
    at: np.ndarray,
    yaw: float,
    delay: int,
    m: Material,
    pose_keys: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Scores (C,) and whether each escapes (C,) when A, standing with capsules ``idle_caps`` (T, 16, 2, 3) and key
    joints ``pose_keys`` (11, 3, root space; None: no pose cost), starts every escape at ``at`` facing ``yaw``,
    ``delay`` frames into the strike whose limb capsules are ``caps_b`` (T, R, 2, 3). A shows each escape ``LAG``
    frames late, and the strike follows A until its aim commits (:func:`tracked`). None when the strike touches A
    before the escape starts (no escape can matter)."""
    rows = colliders.STRIKING_INDEX[s.limb]
    t0, t1 = max(s.peak - s.start + ACTIVE[0], 0), min(s.peak - s.start + ACTIVE[1], s.end - s.start)
    radii = (colliders.RADII[rows][:, None] + colliders.RADII[None, :]).astype(np.float32)
    before = [t for t in range(t0, min(t1 + 1, delay))]
    clear_before = np.inf
    for t in before:
        c = float((colliders.segment_distances(caps_b[t], idle_caps[t]) - radii).min())
        if c < 0:
            return None
        clear_before = min(clear_before, c)
    cost = m.cost
    if pose_keys is not None:
        cost = cost + POSE_COST * np.linalg.norm(m.first_pose - pose_keys, axis=-1).mean(-1)
    ts = np.arange(max(t0, delay), t1 + 1)
    n_esc = len(m.caps)
    if not len(ts):  # the active frames are over before the escape starts
        return np.round(1.0 + min(clear_before, MARGIN_CAP) - cost, 6), np.ones(n_esc, bool)
    r = np.clip(ts - delay - LAG, 0, m.window - 1)
    cand = (rotate_y(m.caps[:, r], np.float32(yaw)) + at.astype(np.float32)).astype(np.float32)  # (C, Ta, 16, 2, 3)
    commit = int(np.clip(s.peak - s.start - COMMIT - delay - LAG, 0, m.window - 1))
    moved = rotate_y(m.root[:, commit], yaw) + at  # (C, 3): A's root when the aim commits
    strike = tracked(caps_b[ts], at, moved)  # (C, Ta, R, 2, 3)
    d = colliders.segment_distances(strike, cand) - radii  # (C, Ta, R, 16)
    per_t = d.reshape(n_esc, len(ts), -1).min(-1)  # (C, Ta)
    clear = np.minimum(per_t.min(-1), clear_before)
    touched = per_t < 0
    first = np.argmax(touched, axis=1)
    flat = d.reshape(n_esc, len(ts), -1)[np.arange(n_esc), first].argmin(-1)
    region = colliders.REGION[flat % 16]
    blocked = m.block & touched.any(1) & (region == colliders.REGIONS.index("arms"))
    escaped = ~touched.any(1) | blocked
    margin = np.where(blocked, BLOCK_MARGIN, np.minimum(clear, MARGIN_CAP))
    score = escaped + margin - cost
    return np.round(score, 6), escaped


def score_rows(scores: np.ndarray) -> np.ndarray:
    """The network's targets (N, ESCAPE_SLOTS) from the searched scores (N, escapes) as stored (float16; NaN where an
    escape was not played): every slot's score, the unplayed and unused ones at ESCAPE_FLOOR."""
    y = np.full((len(scores), ESCAPE_SLOTS), ESCAPE_FLOOR, np.float32)
    y[:, : scores.shape[1]] = np.nan_to_num(scores.astype(np.float32), nan=ESCAPE_FLOOR)
    return y


_SHARED: dict = {}  # the pool's workers read the replay material from here (forked, never pickled)


def _situations(job: tuple[int, tuple[Strike, bool, int]]):
    """One placement of one strike (or its mirror) and every delay: the rows, scores, best slots, whether the best
    escapes, the delays kept and how many were hit before the escape; None when no placement lands. Seeded by the
    job's index, so the result does not depend on the number of workers."""
    n, (s0, is_mirror, _) = job
    clips, idles, m = _SHARED["clips"], _SHARED["idles"], _SHARED["material"]
    rng = np.random.default_rng([_SHARED["seed"], n])
    s = _strike_variant(s0, is_mirror)
    b = clips[(s.name, is_mirror)]
    idle = clips[(idles[int(rng.integers(len(idles)))], is_mirror)]
    found = _landing_placement(s, b, idle, int(rng.integers(0, 30)), rng)
    if found is None:
        return None
    _, pb, pa = found
    caps_b, idle_caps = pb.caps[:, colliders.STRIKING_INDEX[s.limb]].astype(np.float32), pa.caps
    a_root, a_yaw = pa.root_pos * np.array([1.0, 0.0, 1.0]), pa.root_yaw
    keep, scores, best, escaped, skipped = [], [], [], [], 0
    for delay in DELAYS:
        if delay >= len(pa.idx):
            break
        keys = pose(pa.clip.frames, pa.idx[delay : delay + 1])[0, KEY_INDEX, :3]
        scored = score_escapes(s, caps_b, idle_caps, a_root[delay], float(a_yaw[delay]), delay, m, keys)
        if scored is None:
            skipped += 1
            continue
        score, esc = scored
        k = int(np.argmax(score))  # ties: the lowest slot
        keep.append(delay)
        scores.append(score.astype(np.float16))
        best.append(k)
        escaped.append(bool(esc[k]))
    if not keep:
        return np.empty((0,)), None, None, None, None, [], skipped
    d = np.array(keep)
    b_root, b_keys = _series(pb.clip, pb.idx[d] + 1)
    yaw, off = relative(pb.root_pos[d], pb.root_yaw[d], pa.root_pos[d], pa.root_yaw[d])
    o_root, o_keys = carry(b_root, b_keys, yaw, off)
    pose_keys = pose(pa.clip.frames, pa.idx[d])[:, KEY_INDEX]
    x = avoidance_input(o_root, o_keys, pose_keys)
    return x, score_rows(np.stack(scores)), np.stack(scores), np.array(best), np.array(escaped), d, skipped


def _strike_variant(s0: Strike, mirrored: bool) -> Strike:
    return Strike(
        s0.clip,
        s0.start,
        s0.peak,
        s0.end,
        _MIRROR_LIMB[s0.limb] if mirrored else s0.limb,
        s0.kind,
        s0.speed,
        s0.name,
        s0.button,
        s0.origin,
    )


def synthesise_escapes(
    library: str | Path,
    clipdb: ClipDB,
    out: str | Path,
    per_strike: int = PER_STRIKE,
    seed: int = 0,
    hold_out: float = 0.2,
    mirrored: bool = True,
    progress: bool = True,
    jobs_n: int | None = None,
) -> dict:
    """Search the best escape of every situation and write the avoidance dataset (X, Y the scores, labels) and
    escapes.json (the held-out strikes, the escapes, the summary) under ``out``; returns the summary."""
    t_start = time.time()
    out = Path(out)
    escapes = escape_candidates(clipdb)
    if not escapes:
        raise PairsError("the clip database has no dodge, block or step clips to escape with")
    lib = build_clipdb(library)
    strikes = strikes_at_an_opponent(lib, find_strikes(lib))
    if not strikes:
        raise PairsError(f"{library}: no strikes in the clip library")
    held = held_out(strikes, hold_out, seed)
    train = [s for s in strikes if strike_id(s) not in held]
    idles = sorted({c["name"] for c in lib.clips if c["label"] == "idle"})
    if not idles:
        raise PairsError(f"{library}: no idle clips for the defender to stand in")
    names = {s.name for s in train} | set(idles) | {e.clip for e in escapes}
    clips = load_clips(library, names, mirrored)
    missing = sorted({e.clip for e in escapes} - {n for n, _ in clips})
    if missing:
        raise PairsError(f"{library}: the clip database's escape clips {', '.join(missing)} are not in the library")
    m = Material(clips, escapes)
    variants = (False, True) if mirrored else (False,)
    jobs = [(s0, v, j) for s0 in train for v in variants for j in range(per_strike)]
    _SHARED.update(clips=clips, idles=idles, material=m, seed=seed)
    writer = _Writer("avoidance")
    all_scores, labels, per_delay, kinds, unplaced, skipped = [], [], Counter(), Counter(), 0, 0
    workers = max(1, min(jobs_n or (os.cpu_count() or 1), len(jobs)))
    ctx = multiprocessing.get_context("fork") if workers > 1 else None
    pool = ctx.Pool(workers) if ctx else None
    try:
        results = pool.imap(_situations, enumerate(jobs), chunksize=4) if pool else map(_situations, enumerate(jobs))
        for n, ((s0, is_mirror, _), res) in enumerate(
            zip(
                jobs,
                tqdm(results, total=len(jobs), desc="escapes", unit="placement", disable=not progress),
                strict=True,
            )
        ):
            if res is None:
                unplaced += 1
                continue
            xs, ys, scores, best, escaped, delays, n_skipped = res
            skipped += n_skipped
            if not len(xs):
                continue
            writer.add(xs, ys, f"s{n}{'_mirror' if is_mirror else ''}", s0.name, s0.kind, is_mirror)
            all_scores.append(scores)
            labels += best.tolist()
            for d, b, e in zip(delays, best, escaped, strict=True):
                per_delay[(int(d), "rows")] += 1
                per_delay[(int(d), "best_escapes")] += bool(e)
                kinds[escapes[int(b)].kind if e else "none"] += 1
    finally:
        if pool:
            pool.close()
            pool.join()
        _SHARED.clear()
    if not labels:
        raise PairsError(f"{library}: no situation could be placed (no strike lands on a standing defender)")
    summary = {
        "seed": seed,
        "per_strike": per_strike,
        "hold_out": hold_out,
        "mirrored": mirrored,
        "library": str(library),
        **_outcomes(escapes, DELAYS, train, held, kinds, per_delay),
        "placements_not_landing": unplaced,
        "situations_hit_before_the_escape": skipped,
        "score": {**_SCORE, "pose_cost": POSE_COST, "lag": LAG, "tracking": True},
    }
    return _write(out, writer, summary, all_scores, labels, held, t_start)


def _outcomes(escapes, delays, train, held, kinds: Counter, per_delay: Counter) -> dict:
    """The summary's part both searches share: the escapes, the strikes, and how often the best escape escapes."""
    return {
        "delays": list(delays),
        "escapes": [e.to_json() for e in escapes],
        "escape_kinds": dict(Counter(e.kind for e in escapes)),
        "training_strikes": len(train),
        "held_out_strikes": len(held),
        "best_kind": dict(kinds),
        "best_escapes_per_delay": {
            d: round(per_delay[(d, "best_escapes")] / per_delay[(d, "rows")], 3)
            for d in delays
            if per_delay[(d, "rows")]
        },
    }


_SCORE = {"margin_cap": MARGIN_CAP, "block_margin": BLOCK_MARGIN, "travel_cost": TRAVEL_COST, "skate_cost": SKATE_COST}


def _write(out: Path, writer: _Writer, summary: dict, scores: list, labels: list, held: set, t_start: float) -> dict:
    """Write the avoidance dataset (X, Y, meta.json, scores.npy, labels.npy) and escapes.json; the summary."""
    meta = writer.write(out / "avoidance", {"escape_search": summary})
    np.save(out / "avoidance" / "scores.npy", np.concatenate(scores))
    np.save(out / "avoidance" / "labels.npy", np.array(labels, np.int16))
    summary["rows"] = meta["summary"]["rows"]
    summary["seconds"] = round(time.time() - t_start, 1)
    (out / "escapes.json").write_text(json.dumps({"summary": summary, "held_out": sorted(held)}, indent=1))
    return summary


def synthesise_escapes_in_game(
    library: str | Path,
    models_dir: str | Path,
    out: str | Path,
    per_strike: int | None = None,
    seed: int = 0,
    hold_out: float = 0.2,
    top: int | None = None,
    progress: bool = True,
    jobs_n: int | None = None,
    offset_step: int | None = None,
    travel_cost: float = TRAVEL_COST,
    skate_cost: float = GAME_SKATE_COST,
) -> dict:
    """The closed-loop search (:mod:`fightdemo.game.escape_duels`): for each training strike of the shipped move set,
    the rigid search's best escapes of each landing placement and delay played in the game, the best kept; writes
    the same dataset and escapes.json as :func:`synthesise_escapes`, and what the game did with every escape
    (avoidance/outcomes.npz), so :func:`rescore` can weigh it again without playing it again."""
    from fightdemo.control.clipdb import load_clipdb
    from fightdemo.game import escape_duels as ED
    from fightdemo.game.models import load_models

    t_start = time.time()
    out, models_dir = Path(out), Path(models_dir)
    per_strike = per_strike or ED.PER_STRIKE
    top = ED.TOP if top is None else top
    offset_step = offset_step or ED.OFFSET_STEP
    clipdb = load_clipdb(models_dir / "clips.npz")
    escapes = escape_candidates(clipdb, offset_step=offset_step)
    lib = build_clipdb(library)
    held = held_out(strikes_at_an_opponent(lib, find_strikes(lib)), hold_out, seed)
    game_strikes = load_models(models_dir, threads=1).strikes
    idles = sorted({c["name"] for c in lib.clips if c["label"] == "idle"})
    if not idles:
        raise PairsError(f"{library}: no idle clips for the defender to stand in")
    library_names = {e["name"] for e in read_index(library)}
    train = [s for s in game_strikes if strike_id(s) not in held and s.name in library_names]
    if not train:
        raise PairsError(f"{models_dir}: no training strike of the move set is in {library}")
    clips = load_clips(library, {s.name for s in train} | {idles[0]} | {e.clip for e in escapes}, False)
    m = Material(clips, escapes)
    init = (str(models_dir), clips, idles[0], m, escapes, seed, per_strike, top, travel_cost, skate_cost)
    workers = max(1, min(jobs_n or (os.cpu_count() or 1), len(train)))
    writer = _Writer("avoidance")
    all_scores, labels, per_delay, kinds, outcomes, row_delays = [], [], Counter(), Counter(), [], []
    jobs = list(enumerate(train))
    with ED.in_workers(ED.strike_situations, jobs, workers, ED._worker_init, init) as results:
        bar = tqdm(results, total=len(jobs), desc="escapes in the game", unit="strike", disable=not progress)
        for (n, s), rows in zip(jobs, bar, strict=True):
            if not rows:
                continue
            x = np.stack([r[0] for r in rows])
            full = np.full((len(rows), len(escapes)), np.nan, np.float16)
            played = np.full((len(rows), len(escapes), len(ED.OUTCOME_FIELDS)), np.nan, np.float32)
            for i, r in enumerate(rows):
                full[i, r[2]] = r[3]
                played[i, r[2]] = r[6]
            writer.add(x, score_rows(full), f"s{n}", s.name, s.kind, False)
            all_scores.append(full)
            outcomes.append(played)
            for _, best, _, _, escaped, d, _ in rows:
                row_delays.append(d)
                labels.append(best)
                per_delay[(d, "rows")] += 1
                per_delay[(d, "best_escapes")] += escaped
                kinds[escapes[best].kind if escaped else "none"] += 1
    if not labels:
        raise PairsError(f"{models_dir}: no training strike lands on a standing defender")
    summary = {
        "method": "closed loop",
        "seed": seed,
        "per_strike": per_strike,
        "top": top,
        "offset_step": offset_step,
        "hold_out": hold_out,
        "library": str(library),
        "models": str(models_dir),
        **_outcomes(escapes, ED.DELAYS, train, held, kinds, per_delay),
        "score": {
            **_SCORE,
            "travel_cost": travel_cost,
            "skate_cost": skate_cost,
            "skate_tail": ED.SKATE_TAIL,
            "rigid_pose_cost": POSE_COST,
            "rigid_lag": LAG,
        },
    }
    (out / "avoidance").mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out / "avoidance" / "outcomes.npz",
        outcomes=np.concatenate(outcomes),
        delays=np.array(row_delays, np.int16),
        fields=np.array(ED.OUTCOME_FIELDS),
    )
    return _write(out, writer, summary, all_scores, labels, held, t_start)


def rescore(out: str | Path, travel_cost: float = TRAVEL_COST, skate_cost: float = GAME_SKATE_COST) -> dict:
    """Weigh the outcomes an in-game search stored (avoidance/outcomes.npz under ``out``) with other costs and write
    the targets, scores, labels and escapes.json's summary again; the rows (X) stay. Returns the summary."""
    from fightdemo.game import escape_duels as ED

    out = Path(out)
    path = out / "avoidance" / "outcomes.npz"
    if not path.is_file():
        raise PairsError(f"{path}: no outcomes to rescore (written by `fightdemo data escapes` in the game)")
    with np.load(path) as f:
        outcomes, delays = f["outcomes"], f["delays"]
    doc = json.loads((out / "escapes.json").read_text())
    summary = doc["summary"]
    scores = ED.closed_loop_score(outcomes, travel_cost, skate_cost)
    labels = np.argmax(np.nan_to_num(scores, nan=-np.inf), axis=1)  # ties: the lowest slot
    escaped = outcomes[np.arange(len(labels)), labels, 0] == 0
    kinds_of = [Escape.from_json(v).kind for v in summary["escapes"]]
    kinds = Counter(kinds_of[int(b)] if e else "none" for b, e in zip(labels, escaped, strict=True))
    summary["best_kind"] = dict(kinds)
    summary["best_escapes_per_delay"] = {
        str(d): round(float(escaped[delays == d].mean()), 3) for d in sorted(set(delays.tolist()))
    }
    summary["score"] = {**summary["score"], "travel_cost": travel_cost, "skate_cost": skate_cost}
    scores16 = scores.astype(np.float16)
    np.save(out / "avoidance" / "Y.npy", score_rows(scores16))
    np.save(out / "avoidance" / "scores.npy", scores16)
    np.save(out / "avoidance" / "labels.npy", labels.astype(np.int16))
    meta_path = out / "avoidance" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta.setdefault("summary", {})["escape_search"] = summary
    meta_path.write_text(json.dumps(meta, indent=1))
    (out / "escapes.json").write_text(json.dumps(doc, indent=1))
    return summary
