"""From simulation state to what the renderer draws: fighter poses in their colours, and the starting line-up."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fightdemo.game.fighter import Fighter, new_fighter
from fightdemo.game.models import Models
from fightdemo.render.pose import BLUE, RED, FighterPose

COLORS = (RED, BLUE)  # fighter 1, fighter 2
START = ((0.0, 0.0, 0.0), (0.0, 0.0, 2.5))  # as fightdemo run: facing each other 2.5 m apart along z
START_YAW = (0.0, np.pi)


def start_fighters(models: Models, n: int = 2, seed: int = 0) -> list[Fighter]:
    """``n`` fighters at the headless run's start positions (fighter 1 at the origin facing +z, fighter 2 facing it)."""
    return [new_fighter(models, np.array(START[k % 2]) + np.array([0.0, 0.0, 5.0 * (k // 2)]), START_YAW[k % 2], seed=seed + k) for k in range(n)]


def fighter_poses(fighters: Sequence[Fighter], colors: Sequence[tuple[float, float, float]] = COLORS) -> list[FighterPose]:
    """One :class:`FighterPose` per fighter (global rotations and positions of its character), coloured by slot."""
    return [FighterPose(np.array(f.character.rotations), np.array(f.character.positions), colors[k % len(colors)]) for k, f in enumerate(fighters)]
