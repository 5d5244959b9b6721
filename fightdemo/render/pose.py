"""What the renderer draws per fighter: global joint rotations and positions, and a colour."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo.skeleton import CANONICAL, Skeleton, fk

RED = (0.80, 0.20, 0.16)  # sRGB
BLUE = (0.16, 0.34, 0.85)


@dataclass(frozen=True)
class FighterPose:
    rotations: np.ndarray  # (21, 4) global rotations, quaternions (w, x, y, z)
    positions: np.ndarray  # (21, 3) global joint positions, metres
    color: tuple[float, float, float] = RED  # sRGB in 0..1


def pose_from_local(
    local_rot: np.ndarray, root_pos: np.ndarray, color: tuple[float, float, float] = RED, skel: Skeleton = CANONICAL
) -> FighterPose:
    """FighterPose from local joint rotations (J, 4) and the hips position (3,) via forward kinematics."""
    grot, gpos = fk(skel.parents, skel.offsets, np.asarray(local_rot, float), np.asarray(root_pos, float))
    return FighterPose(grot, gpos, color)
