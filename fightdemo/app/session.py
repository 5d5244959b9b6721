"""The game between two frames, without a window: fighters, models, the designer panel's masks, one 30 Hz step at a
time.

``play`` and ``record`` both advance the game through :meth:`Session.advance`, so what a test checks here is what the
window runs: panel edits and file changes are handed to the very next ``sim.step``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from fightdemo.app.overlays import Overlays
from fightdemo.app.panel_state import PanelState
from fightdemo.app.scene import fighter_poses
from fightdemo.app.series_view import SeriesView, step_views
from fightdemo.game.ai import AIState, ai_level
from fightdemo.game.fighter import Fighter, start_fighters
from fightdemo.game.match import MatchState, match_step, new_match, restart_fighters
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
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
    rules: Rules | None = None  # a match (two fighters) when set
    match: MatchState | None = None
    seed: int = 0
    commands: list[list[Command]] = field(default_factory=list)  # per frame, what the step acted on (the replay)
    restarted: bool = False  # the last advance put the fighters back on their start marks (a new round)

    @classmethod
    def start(
        cls, models: Models, n: int = 2, seed: int = 0, overlays: Overlays | None = None, rules: Rules | None = None
    ) -> Session:
        fighters = start_fighters(models, n, seed)
        poses = fighter_poses(fighters)
        return cls(
            models,
            fighters,
            PanelState.from_config(models.layers),
            overlays or Overlays(),
            previous=poses,
            current=poses,
            rules=rules if n == 2 else None,
            match=new_match(rules) if rules is not None and n == 2 else None,
            seed=seed,
        )

    def set_difficulty(self, level: str, players: int = 1) -> None:
        """The opponent AI's difficulty for the fighters no player controls (those after the first ``players``)."""
        lv = ai_level(level)
        self.fighters = [replace(f, ai=AIState(level=lv)) if k >= players else f for k, f in enumerate(self.fighters)]

    def set_levels(self, levels: tuple[str, ...]) -> None:
        """The opponent AI's difficulty per fighter, in order (fighters beyond ``levels`` keep theirs)."""
        self.fighters = [
            replace(f, ai=AIState(level=ai_level(levels[k]))) if k < len(levels) else f
            for k, f in enumerate(self.fighters)
        ]

    def restart(self) -> None:
        """A new match (or, without rules, the fight) from the start marks."""
        if len(self.fighters) == 2:
            self.fighters = restart_fighters(self.fighters, self.models, self.seed)
        else:
            self.fighters = start_fighters(self.models, len(self.fighters), self.seed)
        self.match = new_match(self.rules) if self.match is not None else None
        self.previous = self.current = fighter_poses(self.fighters)
        self.commands, self.frame, self.restarted = [], 0, True

    def advance(self, commands: list[Command]) -> StepInfo:
        """Hot-reload the mask file if it changed, hand the panel's masks to the models, and run one ``sim.step`` (in a
        match: one :func:`match_step`, which may hold both fighters for hit-stop or start the next round)."""
        self.panel.poll_file()
        self.models.layers = self.panel.config
        before = self.fighters
        t0 = time.perf_counter()
        if self.match is None:
            self.fighters, self.info = step(self.fighters, commands, self.models)
            stepped, round_before = True, 0
        else:
            round_before = self.match.round
            self.match, self.fighters, self.info, stepped = match_step(
                self.match, self.fighters, commands, self.models, self.rules, self.seed
            )
        self.restarted = self.match is not None and self.match.round != round_before
        self.commands.append([f.command for f in self.fighters] if stepped else list(commands))
        self.step_ms = (time.perf_counter() - t0) * 1e3
        self.views = step_views(before, self.info) if self.overlays.series and self.info.modules else self.views
        poses = fighter_poses(self.fighters)
        self.previous, self.current = (poses if self.restarted else self.current), poses  # no blend across a reset
        self.frame += 1
        return self.info
