"""The player HUD's state from the match (health, rounds, timer, banners, combos) and the hit sparks as 3D lines.

Plain functions of the match state: the window and the recorder call them once per displayed frame and hand the
result to :class:`fightdemo.render.hud.HudRenderer` and the scene renderer.
"""

from __future__ import annotations

import numpy as np

from fightdemo.game.match import MatchState, banner
from fightdemo.game.rules import Rules
from fightdemo.render.debug import DebugLines
from fightdemo.render.hud import PlayerHud

DRAIN_PER_FRAME = 0.012  # of full health per 30 Hz frame: how fast a bar's red stretch catches up with the health
SPARK_COLOR = (1.0, 0.85, 0.3, 1.0)
BLOCK_COLOR = (0.55, 0.8, 1.0, 1.0)
SPARK_RAYS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0.7, 0.7, 0], [-0.7, 0.7, 0], [0, 0.7, 0.7]]
)


def next_lost(lost: tuple[float, float], health: tuple[float, float]) -> tuple[float, float]:
    """The red stretches one frame on: they drain towards the health (and never lie below it)."""
    return tuple(max(h, lo - DRAIN_PER_FRAME) for lo, h in zip(lost, health, strict=True))  # type: ignore[return-value]


def player_hud(
    match: MatchState,
    rules: Rules,
    names: tuple[str, str],
    lost: tuple[float, float] | None = None,
    caption: str = "",
) -> PlayerHud:
    """The HUD of this frame: health as fractions of full health, wins, the timer in seconds, the banner, combos."""
    health = tuple(h / rules.health for h in match.health)
    return PlayerHud(
        names=names,
        health=health,  # type: ignore[arg-type]
        lost=health if lost is None else lost,  # type: ignore[arg-type]
        wins=match.wins,
        wins_needed=rules.wins_needed,
        timer=match.timer_seconds,
        banner=banner(match, rules, names),
        caption=caption,
        combo=match.combo,
    )


def spark_lines(match: MatchState, rules: Rules, debug: DebugLines | None = None) -> DebugLines | None:
    """Hit sparks as rays bursting from each contact position and fading with age (added to ``debug`` if given)."""
    if not match.sparks:
        return debug
    out = debug if debug is not None else DebugLines(on_top=True)
    for s in match.sparks:
        t = s.age / max(rules.spark_frames, 1)
        inner, outer = 0.03 + 0.1 * t, (0.12 if s.blocked else 0.2) * (0.6 + t)
        p = np.asarray(s.position, float)
        seg = np.stack([p + SPARK_RAYS * inner, p + SPARK_RAYS * outer], axis=1)
        r, g, b, _ = BLOCK_COLOR if s.blocked else SPARK_COLOR
        out.segments.append((seg, (r, g, b, 1.0 - t)))
    return out
