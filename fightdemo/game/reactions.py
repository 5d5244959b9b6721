"""Hit reactions by motion matching over reaction clips, keyed by (region, impact velocity).

Stumbles are half-second windows cut from the dodge clips, falls the Reallusion Fall_* clips from their
start to a little after the body lands; a fall is followed by a DeepMimic get-up (face up or face down,
by where the chest points at the end of the fall). The query asks for a root displacement along the
impact velocity (defender's root space); head hits and fast impacts fall, the rest stumble. The impact
velocity itself is layered additively onto the root channel, fading over the stumble, so the body is
pushed the way it was hit whichever clip matched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo.control.clipdb import ClipDB
from fightdemo.game.matching import HEAD, FrameDB, Play, build_framedb
from fightdemo.skeleton import KEY_JOINTS

STUMBLE_HORIZON, FALL_HORIZON = 15, 60
STUMBLE_FRAMES = 24
FALL_SPEED = 7.0  # m/s: impacts at least this fast fall (head hits fall from FALL_SPEED_HEAD)
FALL_SPEED_HEAD = 4.0
MIN_PUSH = 0.15  # metres of root offset for the slowest hit, plus ...
PUSH_PER_MS = 0.05  # metres per m/s of impact velocity ...
MAX_PUSH = 0.35  # ... at most
PUSH_FRAMES = 15  # the offset fades out over these frames
WEIGHTS = np.array([1.0, 1.0, 0.0, 4.0])
STANDING_HEAD = 1.15
CHEST = KEY_JOINTS.index("Chest")


@dataclass
class ReactionDB:
    stumbles: FrameDB
    falls: FrameDB
    getup_faceup: int
    getup_facedown: int
    stumble_scale: float  # median displacement of the candidates over their horizon, to scale the query
    fall_scale: float


def reaction_db(db: ClipDB) -> ReactionDB:
    stumbles = [
        (k, np.arange(0, db.clips[k]["frames"] - STUMBLE_HORIZON, 2), STUMBLE_FRAMES, "stumble")
        for k in db.find(label="dodge")
    ]
    falls = []
    for k in db.find(label="fall"):
        head = db.frames_of(k).pos[:, HEAD, 1]
        landed = int(np.argmax(head < head.min() + 0.05))
        falls.append((k, np.arange(0, 6, 2), landed + 15, "fall"))
    up, down = db.find(label="getup", name="faceup"), db.find(label="getup", name="facedown")
    if not up or not down:
        raise ValueError("the clip database needs the face-up and face-down get-up clips")
    s, f = build_framedb(db, stumbles, STUMBLE_HORIZON), build_framedb(db, falls, FALL_HORIZON)
    scale = [float(np.median(np.linalg.norm(x.features[:, :2], axis=1))) for x in (s, f)]
    return ReactionDB(s, f, up[0], down[0], max(scale[0], 0.05), max(scale[1], 0.05))


def falls_for(region: str, speed: float) -> bool:
    return speed >= (FALL_SPEED_HEAD if region == "head" else FALL_SPEED)


def choose_reaction(rdb: ReactionDB, region: str, impact_local: np.ndarray, knockout: bool = False) -> Play:
    """The reaction for a hit on ``region`` with impact velocity ``impact_local`` (defender's root space, m/s); a
    ``knockout`` always falls (the match layer then holds the fall's last frame instead of getting up)."""
    v = np.array([impact_local[0], impact_local[2]])
    speed = float(np.linalg.norm(impact_local))
    u = v / max(float(np.linalg.norm(v)), 1e-6)
    fall = knockout or falls_for(region, speed)
    fdb, scale = (rdb.falls, rdb.fall_scale) if fall else (rdb.stumbles, rdb.stumble_scale)
    q = np.array([u[0] * scale, u[1] * scale, 0.0, STANDING_HEAD])
    return fdb.play(fdb.query(q, WEIGHTS))


def getup_after(rdb: ReactionDB, db: ClipDB, fall: Play) -> Play:
    """The get-up that starts from how the fall ended: face up when the chest's forward axis points up."""
    f = db.frames_of(fall.clip)
    clip = rdb.getup_faceup if f.fwd[min(fall.end - 1, f.frames - 1), CHEST, 1] > 0.0 else rdb.getup_facedown
    return Play(clip, 0, db.clips[clip]["frames"], "getup")


def push_offset(impact_local: np.ndarray, frames_since: int) -> np.ndarray:
    """Root-space offset (3,) added to the root channel: along the horizontal impact velocity, fading out."""
    v = np.array([impact_local[0], 0.0, impact_local[2]])
    n = float(np.linalg.norm(v))
    if n < 1e-6 or frames_since >= PUSH_FRAMES:
        return np.zeros(3)
    return v / n * min(MIN_PUSH + n * PUSH_PER_MS, MAX_PUSH) * (1.0 - frames_since / PUSH_FRAMES)
