"""Critically damped springs (D. Holden, "Spring-It-On") predicting the future root trajectory from the stick."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LN2 = 0.69314718056


def halflife_to_damping(halflife: float) -> float:
    return (4.0 * LN2) / (halflife + 1e-5)


def _rows(q) -> np.ndarray:
    """``q`` as a float64 array (no call when it is one already: the runtime passes arrays every step)."""
    return q if type(q) is np.ndarray and q.dtype is _F64 else np.asarray(q, dtype=float)


_F64 = np.dtype(np.float64)


def decay(y: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``t`` as floats and exp(-y t), remembered for the few (damping, times) pairs the runtime asks for every step."""
    t = np.asarray(t, float)
    key = (y, t.tobytes())
    hit = _DECAY.get(key)
    if hit is None:
        if len(_DECAY) > 64:
            _DECAY.clear()
        hit = _DECAY[key] = (t.copy(), np.exp(-y * t))
    return hit


_DECAY: dict = {}


def velocity_spring(
    x: np.ndarray, v: np.ndarray, a: np.ndarray, v_goal: np.ndarray, halflife: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration at times ``t`` (N,) of a point whose velocity springs towards ``v_goal``.

    x, v, a, v_goal: (..., 3); returns arrays (..., N, 3). Exact solution, so any time step is stable.
    """
    y = halflife_to_damping(halflife) / 2.0
    x, v, a, v_goal = (_rows(q)[..., None, :] for q in (x, v, a, v_goal))
    j0 = v - v_goal
    j1 = a + j0 * y
    t, e = decay(y, t)
    t, e = t[:, None], e[:, None]
    pos = e * ((-j1) / (y * y) + (-j0 - j1 * t) / y) + j1 / (y * y) + j0 / y + v_goal * t + x
    vel = e * (j0 + j1 * t) + v_goal
    acc = e * (a - j1 * y * t)
    return pos, vel, acc


def angle_spring(
    angle: float | np.ndarray, rate: float | np.ndarray, goal: float | np.ndarray, halflife: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Angle and angular rate (..., N) at times ``t`` (N,) of an angle springing towards ``goal`` (the shortest way
    round)."""
    angle, rate, goal = (_rows(q)[..., None] for q in (angle, rate, goal))
    goal = angle + (goal - angle + math.pi) % (2 * math.pi) - math.pi
    y = halflife_to_damping(halflife) / 2.0
    j0 = angle - goal
    j1 = rate + j0 * y
    t, e = decay(y, t)
    return e * (j0 + j1 * t) + goal, e * (rate - j1 * y * t)


@dataclass(frozen=True)
class Speeds:
    """Root speeds (m/s) measured on the locomotion dataset (80,000 sampled rows): walk the 75th percentile of the
    rows labelled walk (1.34; at their median 1.07 the governor held 1.09 m/s but the feet glided, 92 cm/s of foot
    skating against 12 at 1.3, measured before the swing lift), run the median of the run rows (2.58), sprint their
    90th percentile (3.32).
    The speeds between walk and run (1.8-2.3 m/s) are the rarest in the data (a trough between the two modes):
    asking for them makes the networks glide."""

    walk: float = 1.3
    run: float = 2.6
    sprint: float = 3.3
    turn_zone: float = 0.35  # stick tilt below this turns the character without moving it
    run_zone: float = 0.75


DEFAULT_SPEEDS = Speeds()


def stick_speed(magnitude: float, sprint: bool, speeds: Speeds = DEFAULT_SPEEDS) -> float:
    """Commanded speed: none inside the turn zone, walk, run at full tilt, sprint when the stick is pressed."""
    if magnitude < speeds.turn_zone:
        return 0.0
    if sprint:
        return speeds.sprint
    return speeds.walk if magnitude < speeds.run_zone else speeds.run
