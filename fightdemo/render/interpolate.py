"""Display-rate interpolation between two 30 Hz simulation states."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fightdemo import quat
from fightdemo.render.pose import FighterPose


def interpolate_pose(a: FighterPose, b: FighterPose, t: float) -> FighterPose:
    """Pose at fraction t in [0, 1] from a to b: positions lerp, rotations slerp (shortest path); b's colour."""
    t = float(np.clip(t, 0.0, 1.0))
    pos = (1.0 - t) * np.asarray(a.positions) + t * np.asarray(b.positions)
    return FighterPose(quat.slerp(np.asarray(a.rotations, float), np.asarray(b.rotations, float), t), pos, b.color)


def interpolate_poses(a: Sequence[FighterPose], b: Sequence[FighterPose], t: float) -> list[FighterPose]:
    """Per-fighter :func:`interpolate_pose` of two simulation states."""
    return [interpolate_pose(pa, pb, t) for pa, pb in zip(a, b, strict=True)]


def interpolation_fraction(time_since_step: float, sim_dt: float = 1.0 / 30.0) -> float:
    """Fraction between the previous and the latest simulation state for a display frame ``time_since_step`` after the
    latest step."""
    return float(np.clip(time_since_step / sim_dt, 0.0, 1.0))
