"""From simulation state to what the renderer draws: fighter poses in their colours."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fightdemo.game.fighter import Fighter
from fightdemo.render.pose import BLUE, RED, FighterPose

COLORS = (RED, BLUE)  # fighter 1, fighter 2


def fighter_poses(
    fighters: Sequence[Fighter], colors: Sequence[tuple[float, float, float]] = COLORS
) -> list[FighterPose]:
    """One :class:`FighterPose` per fighter (global rotations and positions of its character), coloured by slot."""
    return [
        FighterPose(np.array(f.character.rotations), np.array(f.character.positions), colors[k % len(colors)])
        for k, f in enumerate(fighters)
    ]
