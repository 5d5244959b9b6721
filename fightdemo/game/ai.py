"""A small opponent AI for a fighter without a player: approach, keep distance, attack in range, avoid when attacked.

Pure: the command comes from both fighters' states and a seeded generator, so a run stays deterministic.
Sticks are in the world frame of a camera at yaw 0 (+Z forward, -X right), as :func:`stick_goal` reads them.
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
class AIState:
    cooldown: int = 30
    watched: frozenset[str] = frozenset()  # opponent strikes already decided on (behaviour@launch frame)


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
) -> tuple[Command, AIState]:
    """This step's command and the next AI state.

    ``opp_strikes``: the opponent's strikes being played (behaviour -> launch frame); ``busy``: this fighter
    is attacking, avoiding or reacting (no new attack; an avoidance still may start while it attacks, which cuts
    its own strike off, but not while it avoids or reels: the game ignores that press).
    """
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
    fresh = {f"{k}@{v}" for k, v in opp_strikes.items()} - watched
    if fresh:
        watched = watched | fresh
        avoid = rng.random() < AVOID_CHANCE
    if not avoid and not busy and cooldown == 0 and dist < ATTACK_RANGE:
        attack = True
        cooldown = int(rng.integers(*COOLDOWN))
    kind = str(rng.choice(("punch", "punch", "kick"))) if attack else ""
    cmd = Command(move=move, sprint=sprint, punch=kind == "punch", kick=kind == "kick", avoid=avoid, ai=True)
    return cmd, AIState(cooldown, frozenset(w for w in watched if w.split("@")[0] in opp_strikes))
