"""The game between two frames, without a window: fighters, models, the designer panel's masks, one 30 Hz step at a
time.

``play`` and ``record`` both advance the game through :meth:`Session.advance`, so what a test checks here is what the
window runs: panel edits and file changes are handed to the very next ``sim.step``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from fightdemo.app.overlays import Overlays
from fightdemo.app.panel_state import PanelState
from fightdemo.app.scene import fighter_poses
from fightdemo.app.series_view import SeriesView, step_views
from fightdemo.game.fighter import Fighter, start_fighters
from fightdemo.game.models import Models
from fightdemo.game.sim import StepInfo, step
from fightdemo.input.command import Command
from fightdemo.render.pose import FighterPose


@dataclass
class Session:
    models: Models
    fighters: list[Fighter]
    panel: PanelState
    overlays: Overlays = field(default_factory=Overlays)
    info: StepInfo | None = None
    views: list[SeriesView] | None = None  # the last step's module and mixed series (with the series overlay on)
    previous: list[FighterPose] = field(default_factory=list)  # poses before the last step (interpolation start)
    current: list[FighterPose] = field(default_factory=list)
    step_ms: float = 0.0
    frame: int = 0

    @classmethod
    def start(cls, models: Models, n: int = 2, seed: int = 0, overlays: Overlays | None = None) -> Session:
        fighters = start_fighters(models, n, seed)
        poses = fighter_poses(fighters)
        return cls(
            models,
            fighters,
            PanelState.from_config(models.layers),
            overlays or Overlays(),
            previous=poses,
            current=poses,
        )

    def advance(self, commands: list[Command]) -> StepInfo:
        """Hot-reload the mask file if it changed, hand the panel's masks to the models, and run one ``sim.step``."""
        self.panel.poll_file()
        self.models.layers = self.panel.config
        before = self.fighters
        t0 = time.perf_counter()
        self.fighters, self.info = step(self.fighters, commands, self.models)
        self.step_ms = (time.perf_counter() - t0) * 1e3
        self.views = step_views(before, self.info) if self.overlays.series else None
        self.previous, self.current = self.current, fighter_poses(self.fighters)
        self.frame += 1
        return self.info
