"""The control series of a step, for display: each active module's future series and the mixed result, in world space.

``sim.step`` reports them in its ``StepInfo`` (``modules``, ``mixed``): the overlay shows exactly what the
generator was fed, at no extra cost. :func:`control_series` asks what the next step would mix without taking it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from fightdemo import quat
from fightdemo.game.fighter import Fighter
from fightdemo.game.models import Models
from fightdemo.game.sim import StepInfo, step
from fightdemo.input.command import Command
from fightdemo.layering import CHANNELS, R_POS, Series
from fightdemo.layout import POS


@dataclass(frozen=True)
class SeriesView:
    """One fighter's step: behaviour -> (series, blend weight), the mixed series, and the root frame they are in."""

    modules: dict[str, tuple[Series, float]]
    mixed: Series
    root_pos: np.ndarray  # (3,)
    root_yaw: float


def step_views(fighters_before: list[Fighter], info: StepInfo) -> list[SeriesView]:
    """The views of a step that started from ``fighters_before`` and reported ``info``."""
    return [
        SeriesView(m, mixed, np.array(f.character.root_pos, float), float(f.character.root_yaw))
        for f, m, mixed in zip(fighters_before, info.modules, info.mixed, strict=True)
    ]


def control_series(fighters: list[Fighter], commands: list[Command], models: Models) -> list[SeriesView]:
    """The module series and the mixed series the next ``sim.step`` would feed the generator (the fighters are left
    untouched)."""
    fs = [copy.deepcopy(f) for f in fighters]  # the step draws from the fighters' rngs: leave the real ones alone
    _, info = step(fs, commands, models)
    return step_views(fighters, info)


def to_world(view: SeriesView, local: np.ndarray) -> np.ndarray:
    """Root-space points (..., 3) of ``view`` in world space."""
    q = quat.from_yaw(np.asarray(view.root_yaw, float))
    return quat.rotate(np.broadcast_to(q, np.shape(local)[:-1] + (4,)), np.asarray(local, float)) + view.root_pos


def channel_curves(view: SeriesView, series: Series, channels: tuple[str, ...] = CHANNELS) -> dict[str, np.ndarray]:
    """World-space polylines (7, 3) of the future samples per channel: the root on the ground, key joints at their
    positions."""
    out = {}
    for c in channels:
        if c == "root":
            local = np.zeros((len(series.root), 3))
            local[:, [0, 2]] = series.root[:, R_POS]
        else:
            local = series.keys[:, CHANNELS.index(c) - 1, POS]
        out[c] = to_world(view, local)
    return out
