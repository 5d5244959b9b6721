"""Aims: the points round the opponent a learned targeting may send a strike to (the slots its network scores).

An aim is one of the opponent's target joints (head, chest, hips), pushed ``depth`` metres further along the line
from the attacker (past the analytic redirect's own :data:`~fightdemo.game.targeting.OVERSHOOT`) and ``lateral``
metres sideways of it, led by the opponent's velocity like the analytic target. The analytic redirect
aims at the joint nearest the strike's peak height at depth 0, lateral 0: one of the slots. A picked aim follows the
opponent until the strike commits (:data:`~fightdemo.game.fighter.COMMIT` frames before its peak), then holds, and
the strike is bent onto it by the analytic redirect's own arithmetic (:func:`~fightdemo.game.targeting.aim`,
:func:`~fightdemo.game.targeting.redirect_arrays`): what is learned is where to aim, per strike and situation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fightdemo.layout import AIM_DEPTHS, AIM_JOINTS, AIM_LATERALS, FPS
from fightdemo.skeleton import CANONICAL


@dataclass(frozen=True)
class AimSlot:
    joint: str  # the opponent's joint aimed at
    depth: float  # metres further along the line from the attacker
    lateral: float  # metres sideways: -X for an attacker facing +Z (its right)

    @property
    def name(self) -> str:
        return f"{self.joint}_d{self.depth:+.2f}_l{self.lateral:+.2f}"


AIMS = tuple(AimSlot(j, d, w) for j in AIM_JOINTS for d in AIM_DEPTHS for w in AIM_LATERALS)
_JOINT = {j: CANONICAL.index(j) for j in AIM_JOINTS}


def analytic_slot(opponent_positions: np.ndarray, peak_height: float) -> int:
    """The slot the analytic redirect aims at: the joint nearest the peak's height, depth 0, lateral 0."""
    heights = [float(opponent_positions[_JOINT[j], 1]) for j in AIM_JOINTS]
    joint = AIM_JOINTS[min(range(len(heights)), key=lambda i: abs(heights[i] - peak_height))]
    return AIMS.index(AimSlot(joint, 0.0, 0.0))


def aim_point(
    slot: int, opponent_positions: np.ndarray, opponent_velocity: np.ndarray, frames_ahead: int, attacker_pos
) -> np.ndarray:
    """World point of aim ``slot`` (:data:`AIMS`) on an opponent at ``opponent_positions`` (21, 3) moving at
    ``opponent_velocity`` (3,), ``frames_ahead`` frames before the strike's peak, for an attacker at
    ``attacker_pos``."""
    a = AIMS[slot]
    p = [float(v) for v in opponent_positions[_JOINT[a.joint]]]
    ahead = max(frames_ahead, 0) / FPS
    p = [p[i] + float(opponent_velocity[i]) * ahead for i in range(3)]
    dx, dz = p[0] - float(attacker_pos[0]), p[2] - float(attacker_pos[2])
    n = max(math.hypot(dx, dz), 1e-6)
    fx, fz = dx / n, dz / n  # along the line from the attacker; sideways is (-fz, fx): -X when it runs along +Z
    return np.array([p[0] + a.depth * fx - a.lateral * fz, p[1], p[2] + a.depth * fz + a.lateral * fx])
