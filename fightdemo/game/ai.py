"""A small opponent AI for a fighter without a player: approach, keep distance, attack in range, avoid when attacked.

Pure: the command comes from both fighters' states and a seeded generator of its own (not the fighter's, so a replay
of its commands leaves the fighter's own random choices as they were), so a run stays deterministic.
Sticks are in the world frame of a camera at yaw 0 (+Z forward, -X right), as :func:`stick_goal` reads them.
Three difficulty levels (:data:`LEVELS`) differ in reaction time, the share of strikes avoided and aggression.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo.input.command import Command

APPROACH = 1.1  # metres between roots farther than which it walks in (sprints beyond SPRINT)
SPRINT = 3.5
RETREAT = 0.75  # closer than this it backs off
ATTACK_RANGE = 1.15  # attacks when the opponent is within this
COOLDOWN = (45, 90)  # frames between its attacks (uniform)
AVOID_CHANCE = 0.6  # of the opponent's strikes it tries to avoid


@dataclass(frozen=True)
class AILevel:
    """One difficulty: how late it notices a strike, how often it then avoids, how often and from how far it
    attacks."""

    name: str = "normal"
    reaction_frames: int = 0  # frames after the opponent's launch before the AI decides whether to avoid it
    avoid_chance: float = AVOID_CHANCE
    cooldown: tuple[int, int] = COOLDOWN
    attack_range: float = ATTACK_RANGE


LEVELS = {
    "easy": AILevel("easy", reaction_frames=10, avoid_chance=0.25, cooldown=(70, 130), attack_range=1.0),
    "normal": AILevel(),
    "hard": AILevel("hard", reaction_frames=0, avoid_chance=0.85, cooldown=(25, 55), attack_range=1.2),
}


def ai_level(name: str) -> AILevel:
    if name not in LEVELS:
        raise ValueError(f"unknown AI difficulty {name!r} (choose from {', '.join(LEVELS)})")
    return LEVELS[name]


@dataclass(frozen=True)
class AIState:
    cooldown: int = 30
    watched: frozenset[str] = frozenset()  # opponent strikes already decided on (behaviour@launch frame)
    level: AILevel = LEVELS["normal"]


def _stick(direction: np.ndarray, mag: float) -> tuple[float, float]:
    n = float(np.hypot(direction[0], direction[2]))
    if n < 1e-9 or mag <= 0:
        return (0.0, 0.0)
    x, z = float(direction[0]), float(direction[2])
    return (min(max(-x / n * mag, -1.0), 1.0), min(max(z / n * mag, -1.0), 1.0))


def ai_command(
    state: AIState,
    me_pos: np.ndarray,
    opp_pos: np.ndarray,
    opp_strikes: dict[str, int],
    busy: bool,
    rng: np.random.Generator,
    now: int | None = None,
) -> tuple[Command, AIState]:
    """This step's command and the next AI state.

    ``opp_strikes``: the opponent's strikes being played (behaviour -> launch frame); ``busy``: this fighter
    is attacking, avoiding or reacting (no new attack; an avoidance still may start while it attacks, which cuts
    its own strike off, but not while it avoids or reels: the game ignores that press); ``now``: the frame the launch
    frames count in (a strike is noticed ``level.reaction_frames`` after its launch; None: at once).
    """
    lv = state.level
    d = opp_pos - me_pos
    dist = float(np.hypot(d[0], d[2]))
    move, sprint = (0.0, 0.0), False
    if dist > APPROACH:
        move, sprint = _stick(d, 1.0 if dist > SPRINT else 0.6), dist > SPRINT
    elif dist < RETREAT:
        move = _stick(-d, 0.5)
    cooldown = max(state.cooldown - 1, 0)
    watched = state.watched
    avoid = attack = False
    fresh = {f"{k}@{v}" for k, v in opp_strikes.items() if now is None or now - v >= lv.reaction_frames} - watched
    if fresh:
        watched = watched | fresh
        avoid = rng.random() < lv.avoid_chance
    if not avoid and not busy and cooldown == 0 and dist < lv.attack_range:
        attack = True
        cooldown = int(rng.integers(*lv.cooldown))
    kind = str(rng.choice(("punch", "punch", "kick"))) if attack else ""
    cmd = Command(move=move, sprint=sprint, punch=kind == "punch", kick=kind == "kick", avoid=avoid, ai=True)
    return cmd, AIState(cooldown, frozenset(w for w in watched if w.split("@")[0] in opp_strikes), lv)
