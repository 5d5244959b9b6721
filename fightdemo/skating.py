"""Foot skating: how far planted feet slide, the measure the evaluations report and the escape search scores."""

from __future__ import annotations

import numpy as np

from fightdemo.layout import FPS
from fightdemo.skeleton import CANONICAL

PLANTED_HEIGHT = (0.05, 0.11)  # toe, ankle heights (m) under which a foot counts as planted


def foot_skating(pos: np.ndarray, fps: float = FPS) -> float:
    """cm per second of horizontal travel of planted feet (joint positions (T, 21, 3)): the toe while it touches the
    floor, else the ankle while it does (so rolling over the toes is not counted as sliding)."""
    total = 0.0
    for s in "LR":
        toe, ankle = pos[:, CANONICAL.index(f"Toes_{s}")], pos[:, CANONICAL.index(f"Foot_{s}")]
        toe_down, ankle_down = toe[:, 1] < PLANTED_HEIGHT[0], ankle[:, 1] < PLANTED_HEIGHT[1]
        step_toe = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=-1)
        step_ankle = np.linalg.norm(np.diff(ankle[:, [0, 2]], axis=0), axis=-1)
        both_toe = toe_down[1:] & toe_down[:-1]
        both_ankle = ankle_down[1:] & ankle_down[:-1] & ~both_toe
        total += float(step_toe[both_toe].sum() + step_ankle[both_ankle].sum())
    return 100.0 * total / (len(pos) / fps)
