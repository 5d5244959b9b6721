"""Avoidance by motion matching (paper A.6, here without a network): from the opponent's incoming strike, the
dodge, block or parry clip frame whose next half second moves the body away from it.

The query asks for a root displacement away from the attacker (and, for a strike at head height, a duck);
candidates are every other frame of the dodge and block clips (Dodge_*, Shield_Block*, Sword_Parry*).
"""

from __future__ import annotations

import numpy as np

from fightdemo.control.clipdb import ClipDB
from fightdemo.game.matching import FrameDB, Play, build_framedb

HORIZON = 15  # frames the displacement feature looks ahead (the wind-up of a strike)
WINDOW = 36  # frames an avoidance plays for
AWAY = 0.6  # metres the query asks to move away within HORIZON frames
WEIGHTS = np.array([1.0, 1.0, 1.0, 4.0])  # dx, dz, head drop, head height (start upright)
STANDING_HEAD = 1.15  # metres: head height the query starts from


def avoidance_db(db: ClipDB) -> FrameDB:
    entries = []
    for label in ("dodge", "block"):
        for k in db.find(label=label):
            n = db.clips[k]["frames"]
            entries.append((k, np.arange(0, max(n - HORIZON, 1), 2), WINDOW, label))
    return build_framedb(db, entries, HORIZON)


def avoidance_query(attacker_local: np.ndarray, target_height: float) -> np.ndarray:
    """Query (4,) for an attacker at ``attacker_local`` (defender's root space) striking at ``target_height``."""
    d = np.array([attacker_local[0], attacker_local[2]])
    away = -d / max(float(np.linalg.norm(d)), 1e-6) * AWAY
    duck = 0.3 if target_height > 1.3 else 0.0
    return np.array([away[0], away[1], duck, STANDING_HEAD])


def choose_avoidance(fdb: FrameDB, attacker_local: np.ndarray, target_height: float) -> Play:
    """The avoidance clip window to play against a strike from ``attacker_local`` at ``target_height``."""
    return fdb.play(fdb.query(avoidance_query(attacker_local, target_height), WEIGHTS))
