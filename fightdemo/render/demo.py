"""Procedural poses for screenshots, tests and the render benchmark (no trained model needed)."""

from __future__ import annotations

import numpy as np

from fightdemo import quat
from fightdemo.render.pose import BLUE, RED, FighterPose, pose_from_local
from fightdemo.skeleton import CANONICAL, hip_height

X, Y, Z = np.eye(3)


def _rot(axis: np.ndarray, deg: float) -> np.ndarray:
    return quat.from_axis_angle(axis, np.radians(deg))


def guard_local(t: float = 0.0, swing: float = 1.0) -> np.ndarray:
    """Local rotations (21, 4) of a fighting guard; ``swing`` > 0 adds a procedural swing of arms and legs at time t
    (s)."""
    s = CANONICAL
    q = quat.identity((len(s.names),))
    ph = 2 * np.pi * 1.2 * t
    a, b = swing * np.sin(ph), swing * np.sin(ph + 1.3)
    q[s.index("Spine")] = _rot(X, 6 + 4 * a)
    q[s.index("Chest")] = _rot(Y, 12 * b)
    q[s.index("Neck")] = _rot(X, -6)
    for side, sign in (("_L", 1.0), ("_R", -1.0)):
        k = a if sign > 0 else -a
        # upper arm down and forward, forearm up towards the face
        q[s.index("UpperArm" + side)] = quat.mul(_rot(Y, -sign * (55 + 25 * k)), _rot(Z, -sign * 62))
        q[s.index("LowerArm" + side)] = _rot(Y, -sign * (105 - 30 * k))
        q[s.index("Hand" + side)] = _rot(X, -20)
        q[s.index("UpperLeg" + side)] = quat.mul(
            _rot(X, -(22 + 14 * sign + 12 * k)), _rot(Z, sign * 8)
        )  # left leg leads
        q[s.index("LowerLeg" + side)] = _rot(X, 30 + 18 * max(k, 0))
        q[s.index("Foot" + side)] = _rot(X, -8)
    return q


def fighter_pose(
    x: float, z: float, yaw_deg: float, color: tuple[float, float, float], t: float = 0.0, swing: float = 1.0
) -> FighterPose:
    """A guard pose standing on the ground at (x, z), facing yaw (0 = +Z, 90 = +X)."""
    q = guard_local(t, swing)
    q[0] = quat.mul(_rot(Y, yaw_deg), q[0])
    return pose_from_local(q, np.array([x, hip_height() - 0.06, z]), color)


def two_fighters(t: float = 0.0, separation: float = 1.6, swing: float = 1.0) -> list[FighterPose]:
    """Red fighter on the left facing +X, blue one on the right facing -X, ``separation`` metres apart."""
    return [
        fighter_pose(-separation / 2, 0.0, 90.0, RED, t, swing),
        fighter_pose(separation / 2, 0.0, -90.0, BLUE, t + 0.4, swing),
    ]


def bent_elbow_local(angle_deg: float = 90.0, side: str = "_L") -> np.ndarray:
    """Rest pose with one elbow bent by ``angle_deg`` (forearm swinging forward, towards +Z)."""
    q = quat.identity((len(CANONICAL.names),))
    sign = 1.0 if side == "_L" else -1.0
    q[CANONICAL.index("LowerArm" + side)] = _rot(Y, -sign * angle_deg)
    return q
