"""The avoidance and targeting networks' input vectors, shared by the searches (training rows) and the runtime (one
batched call per network per step), so both build them with the same code, and moving series between spaces.

A space (a fighter's root space, or T_B^A of paper section 5: origin at the attacker B's root, forward from B
towards the defender A) is given by its origin (3,) and yaw (rad about +Y, 0 facing +Z) in the world; a series in
one space is carried into another by :func:`carry` with the yaw and offset of the first space in the second
(:func:`relative`).
"""

from __future__ import annotations

import numpy as np

from fightdemo.features import gating
from fightdemo.layout import (
    AVOIDANCE_INPUT,
    FUTURE_SAMPLES,
    FWD,
    POS,
    STRIKING_LIMBS,
    TARGETING_INPUT,
    UP,
    VEL,
)
from fightdemo.skeleton import KEY_JOINTS

_LIMBS = np.array([KEY_JOINTS.index(n) for n in STRIKING_LIMBS])


def rotate_y(v: np.ndarray, yaw: np.ndarray | float) -> np.ndarray:
    """Vectors (..., 3) rotated about +Y by ``yaw`` (broadcast over the leading axes)."""
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    x, z = v[..., 0:1], v[..., 2:3]
    return np.concatenate([c * x + s * z, v[..., 1:2], c * z - s * x], axis=-1)


def relative(origin: np.ndarray, yaw: np.ndarray, to_origin: np.ndarray, to_yaw: np.ndarray):
    """Yaw (...) and offset (..., 3) of the space (origin, yaw) inside the space (to_origin, to_yaw)."""
    return np.asarray(yaw) - np.asarray(to_yaw), rotate_y(
        np.asarray(origin) - np.asarray(to_origin), -np.asarray(to_yaw)
    )


def carry(root: np.ndarray, keys: np.ndarray, yaw, offset) -> tuple[np.ndarray, np.ndarray]:
    """A series root (..., 7, 8), keys (..., 7, 11, 12) from its space into one in which that space has ``yaw`` (...)
    and ``offset`` (..., 3): positions rotated and moved, directions and velocities rotated, the yaw field turned."""
    yaw = np.asarray(yaw, dtype=float)
    off = np.asarray(offset, dtype=float)
    r = np.array(root, dtype=float)
    k = np.array(keys, dtype=float)
    ys = yaw[..., None]  # per sample
    for a in (0, 2, 4):
        v = np.stack([r[..., a], np.zeros_like(r[..., a]), r[..., a + 1]], axis=-1)
        v = rotate_y(v, ys)
        if a == 0:
            v = v + off[..., None, :]
        r[..., a], r[..., a + 1] = v[..., 0], v[..., 2]
    r[..., 7] += ys
    yk = yaw[..., None, None]
    k[..., POS] = rotate_y(k[..., POS], yk) + off[..., None, None, :]
    for part in (FWD, UP, VEL):
        k[..., part] = rotate_y(k[..., part], yk)
    return r, k


def limb_distances(opponent_keys: np.ndarray, pose_keys: np.ndarray) -> np.ndarray:
    """Distances (..., 7, 4, 11) from the opponent's hands and feet at each future sample to the defender's key
    joints now, both in the defender's root space."""
    limbs = opponent_keys[..., :, _LIMBS, None, POS]  # (..., 7, 4, 1, 3)
    return np.linalg.norm(limbs - pose_keys[..., None, None, :, POS], axis=-1)


def future_speeds(keys: np.ndarray) -> np.ndarray:
    """Key-joint speed magnitudes (..., 7, 11) of a future series' keys (..., 7, 11, 12)."""
    pad = np.zeros(keys.shape[:-3] + (6,) + keys.shape[-2:])
    return gating(np.concatenate([pad, keys], axis=-3))


def avoidance_input(opp_root: np.ndarray, opp_keys: np.ndarray, pose_keys: np.ndarray) -> np.ndarray:
    """Avoidance rows (N, input size): the opponent's future series (N, 7, 8), (N, 7, 11, 12) and the defender's
    key-joint pose (N, 11, 12), all in the defender's root space."""
    x = AVOIDANCE_INPUT.empty((len(opp_root),))
    AVOIDANCE_INPUT.set(x, "opponent_root", opp_root)
    AVOIDANCE_INPUT.set(x, "opponent_keys", opp_keys)
    AVOIDANCE_INPUT.set(x, "pose", pose_keys)
    AVOIDANCE_INPUT.set(x, "distances", limb_distances(opp_keys, pose_keys))
    AVOIDANCE_INPUT.set(x, "gating", future_speeds(opp_keys))
    return x


def targeting_input(
    root: np.ndarray, keys: np.ndarray, opponent_keys: np.ndarray, opponent_root: np.ndarray
) -> np.ndarray:
    """Targeting rows (N, input size): the strike's future series (N, 7, 8), (N, 7, 11, 12), the opponent's key-joint
    positions (N, 11, 3) and root (N, 6: position xz, facing xz, velocity xz), in the attacker's root space."""
    x = TARGETING_INPUT.empty((len(root),))
    TARGETING_INPUT.set(x, "control_root", root)
    TARGETING_INPUT.set(x, "control_keys", keys)
    TARGETING_INPUT.set(x, "opponent_keys", opponent_keys)
    TARGETING_INPUT.set(x, "opponent_root", opponent_root)
    TARGETING_INPUT.set(x, "gating", future_speeds(keys))
    return x


def opponent_root(pos: np.ndarray, yaw: np.ndarray, vel: np.ndarray, space_pos, space_yaw) -> np.ndarray:
    """The opponent's root (..., 6) in a space: position xz, facing direction xz, velocity xz."""
    p = rotate_y(np.asarray(pos) - np.asarray(space_pos), -np.asarray(space_yaw))
    rel = np.asarray(yaw) - np.asarray(space_yaw)
    v = rotate_y(np.asarray(vel), -np.asarray(space_yaw))
    return np.stack([p[..., 0], p[..., 2], np.sin(rel), np.cos(rel), v[..., 0], v[..., 2]], axis=-1)


assert FUTURE_SAMPLES == 7
