"""Hit reactions by motion matching over reaction clips, keyed by (region, impact velocity).

Stumbles are half-second windows cut from the dodge clips, falls the Reallusion Fall_* clips (not the
spinning ones, which turn on the spot first) from where the body starts to go to a little after it lands;
a fall is followed by a DeepMimic get-up entered at the frame whose lying pose is nearest the fall's last
(face up or face down, joint heights). The query asks for a root displacement along the
impact velocity (defender's root space); head hits and fast impacts fall, the rest stumble. The clips
only step back, left and right, so the matched clip's path is bent onto the impact direction (its
facings kept), and the impact velocity is layered additively onto the root channel, fading over the
stumble: the body goes the way it was hit whichever clip matched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fightdemo.control.clipdb import ClipDB
from fightdemo.game.matching import HEAD, FrameDB, Play, build_framedb
from fightdemo.layout import FPS
from fightdemo.skeleton import KEY_JOINTS

STUMBLE_HORIZON, FALL_HORIZON = 15, 60
STUMBLE_FRAMES = 24
FALL_ONSET_SPEED = 0.5  # m/s of the root from which a fall clip is going somewhere ...
FALL_LEAD = 0  # ... and the frames of it played before that
FALL_SPEED = 7.0  # m/s: impacts at least this fast fall (head hits fall from FALL_SPEED_HEAD)
FALL_SPEED_HEAD = 4.0
MIN_PUSH = 0.45  # metres of root offset for the slowest hit, plus ...
PUSH_PER_MS = 0.05  # metres per m/s of impact velocity ...
MAX_PUSH = 0.8  # ... at most
PUSH_FRAMES = 15  # the offset fades out over these frames
PATH_FRAMES = 15  # frames over which a reaction's direction is taken (the combat summary's agreement measures 15)
CARRY = 1.6  # share of the defender's velocity at the hit that its body carries on through the reaction's start
MIN_PATH = 0.02  # m: a matched reaction that travels less keeps its path (no direction to bend)
WEIGHTS = np.array([1.0, 1.0, 0.0, 4.0])
STANDING_HEAD = 1.15
GETUP_SEARCH = 0.4  # share of a get-up clip, from its start, where it may be entered
GETUP_WEIGHTS = np.array([1.0] * len(KEY_JOINTS) + [4.0, 4.0])  # joint heights (m); chest axes count more
CHEST = KEY_JOINTS.index("Chest")


@dataclass
class ReactionDB:
    stumbles: FrameDB
    falls: FrameDB
    getup_faceup: int
    getup_facedown: int
    stumble_scale: float  # median displacement of the candidates over their horizon, to scale the query
    fall_scale: float
    stumble_paths: np.ndarray | None = None  # (N, 2) each candidate's root displacement over its first PATH_FRAMES
    fall_paths: np.ndarray | None = None


def reaction_db(db: ClipDB) -> ReactionDB:
    stumbles = [
        (k, np.arange(0, db.clips[k]["frames"] - STUMBLE_HORIZON, 2), STUMBLE_FRAMES, "stumble")
        for k in db.find(label="dodge")
    ]
    falls = []
    for k in db.find(label="fall"):
        if "spin" in db.clips[k]["name"].lower():  # the spinning falls turn on the spot for their first half second
            continue
        f = db.frames_of(k)
        head = f.pos[:, HEAD, 1]
        landed = int(np.argmax(head < head.min() + 0.05))
        # the falls stagger on the spot for most of a second first: start where the body starts to go
        moving = np.linalg.norm(f.root_vel[:, [0, 2]], axis=1) > FALL_ONSET_SPEED
        onset = int(np.argmax(moving[:landed])) if moving[:landed].any() else 0
        first = max(onset - FALL_LEAD, 0)
        falls.append((k, np.arange(first, first + 6, 2), landed + 15 - first, "fall"))
    up, down = db.find(label="getup", name="faceup"), db.find(label="getup", name="facedown")
    if not up or not down:
        raise ValueError("the clip database needs the face-up and face-down get-up clips")
    s, f = build_framedb(db, stumbles, STUMBLE_HORIZON), build_framedb(db, falls, FALL_HORIZON)
    scale = [float(np.median(np.linalg.norm(x.features[:, :2], axis=1))) for x in (s, f)]
    paths = [build_framedb(db, entries, PATH_FRAMES).features[:, :2] for entries in (stumbles, falls)]
    return ReactionDB(s, f, up[0], down[0], max(scale[0], 0.05), max(scale[1], 0.05), *paths)


def falls_for(region: str, speed: float) -> bool:
    return speed >= (FALL_SPEED_HEAD if region == "head" else FALL_SPEED)


def choose_reaction(
    rdb: ReactionDB,
    region: str,
    impact_local: np.ndarray,
    moving_local: np.ndarray | None = None,
    knockout: bool = False,
) -> Play:
    """The reaction for a hit on ``region`` with impact velocity ``impact_local`` (defender's root space, m/s), on a
    defender moving at ``moving_local`` (root space, m/s): its path is bent so that, with the way the body was already
    going, the first half second takes it the way of the hit. A ``knockout`` always falls (the match layer then holds
    the fall's last frame instead of getting up)."""
    v = np.array([impact_local[0], impact_local[2]])
    speed = float(np.linalg.norm(impact_local))
    u = v / max(float(np.linalg.norm(v)), 1e-6)
    fall = knockout or falls_for(region, speed)
    fdb, scale = (rdb.falls, rdb.fall_scale) if fall else (rdb.stumbles, rdb.stumble_scale)
    q = np.array([u[0] * scale, u[1] * scale, 0.0, STANDING_HEAD])
    i = fdb.query(q, WEIGHTS)
    play = fdb.play(i)
    # the few reaction clips step back, left or right: bend the matched one's path onto the impact direction, by
    # where it goes in the first half second (a spinning fall's first steps may leave the way its landing lies)
    paths = rdb.fall_paths if fall else rdb.stumble_paths
    dx, dz = (paths if paths is not None else fdb.features)[i, :2]
    if math.hypot(dx, dz) < MIN_PATH:  # a fall that only starts moving later: its whole path
        dx, dz = fdb.features[i, :2]
    length = math.hypot(dx, dz)
    if length < MIN_PATH or math.hypot(u[0], u[1]) < 0.5:
        return play
    wx, wz = u[0] * length, u[1] * length
    if moving_local is not None:
        # the body carries its momentum on over the path's frames: aim off the part of it that would take the body
        # sideways of the hit or against it (a body already going the way of the hit keeps the plain path)
        mx, mz = (CARRY * moving_local[0] * PATH_FRAMES / FPS, CARRY * moving_local[2] * PATH_FRAMES / FPS)
        along = mx * u[0] + mz * u[1]
        keep = max(along, 0.0)
        wx -= mx - keep * u[0]
        wz -= mz - keep * u[1]
    turn = (math.atan2(wx, wz) - math.atan2(dx, dz) + math.pi) % (2 * math.pi) - math.pi
    return replace(play, turn=turn)


def lying_features(db: ClipDB, clip: int, frames: np.ndarray) -> np.ndarray:
    """How a body lies at clip ``frames`` (N,) -> (N, 13): every key joint's height, and the chest's forward and up
    axes' vertical parts (face up, face down, on the side), none of which depends on where the body lies or faces."""
    f = db.frames_of(clip)
    return np.concatenate([f.pos[frames][:, :, 1], f.fwd[frames][:, [CHEST], 1], f.up[frames][:, [CHEST], 1]], axis=1)


def getup_after(rdb: ReactionDB, db: ClipDB, fall: Play) -> Play:
    """The get-up that starts from how the fall ended: of the face-up and face-down get-ups, the frame within their
    first :data:`GETUP_SEARCH` of the clip whose lying pose (:func:`lying_features`) is nearest the fall's last
    frame's; the get-up plays from there to its end."""
    last = min(fall.end - 1, db.clips[fall.clip]["frames"] - 1)
    target = lying_features(db, fall.clip, np.array([last]))[0]
    best = None
    for clip in (rdb.getup_faceup, rdb.getup_facedown):
        n = db.clips[clip]["frames"]
        frames = np.arange(max(int(n * GETUP_SEARCH), 1))
        d = np.sum(GETUP_WEIGHTS * (lying_features(db, clip, frames) - target) ** 2, axis=1)
        k = int(np.argmin(d))
        if best is None or d[k] < best[0]:
            best = (float(d[k]), clip, int(frames[k]))
    _, clip, start = best
    return Play(clip, start, db.clips[clip]["frames"], "getup")


def push_offset(impact_local: np.ndarray, frames_since: int) -> np.ndarray:
    """Root-space offset (3,) added to the root channel: along the horizontal impact velocity, fading out."""
    v = np.array([impact_local[0], 0.0, impact_local[2]])
    n = float(np.linalg.norm(v))
    if n < 1e-6 or frames_since >= PUSH_FRAMES:
        return np.zeros(3)
    return v / n * min(MIN_PUSH + n * PUSH_PER_MS, MAX_PUSH) * (1.0 - frames_since / PUSH_FRAMES)
