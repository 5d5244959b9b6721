"""Locomotion module at runtime (paper appendix A.1, section 8's stick mapping).

The left stick gives a goal velocity in the camera's frame and, when it is rolled, an integrated
turn of the facing; critically damped springs turn those into the future root trajectory; the
locomotion network reads that trajectory with the character's key-joint state and the feet's local
motion phases, and returns the future control series and the phase update.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fightdemo import kernels, rotmat
from fightdemo.character import CharacterState, batch
from fightdemo.control.spring import DEFAULT_SPEEDS, Speeds, decay, halflife_to_damping, stick_speed
from fightdemo.evolve import evolve
from fightdemo.layering import Series
from fightdemo.layout import (
    FPS,
    FUTURE_SAMPLES,
    LOCOMOTION_INPUT,
    LOCOMOTION_OUTPUT,
    PRESENT,
    ROOT_FIELDS,
    WINDOW_STEP,
)
from fightdemo.skeleton import KEY_JOINTS

HISTORY = PRESENT * WINDOW_STEP + 1  # frames of history kept: i-30 .. i, as the character's
PAST_ROWS = slice(0, HISTORY - 1, WINDOW_STEP)  # history rows (oldest first) of the past samples i-30, i-25, ..., i-5
FUTURE_TIMES = np.arange(FUTURE_SAMPLES) * WINDOW_STEP / FPS  # 0 .. 1 s
TURN_ZONE_MIN = 0.2  # stick tilt from which its rotation counts as turning
VELOCITY_HALFLIFE = 0.25  # s
FACING_HALFLIFE = 0.2  # s
TRAJECTORY_TRUST = 0.5  # how much the output root channel is pulled onto the spring trajectory
SUB_TIMES = np.arange(FUTURE_SAMPLES * WINDOW_STEP - WINDOW_STEP + 1) / FPS  # every frame of the next second
PICK = slice(
    0, FUTURE_SAMPLES * WINDOW_STEP - WINDOW_STEP + 1, WINDOW_STEP
)  # the samples of the series among SUB_TIMES
NOW_ROWS = slice(
    0, HISTORY, WINDOW_STEP
)  # past samples then the present frame (slices: the rows are gathered as views)
_PICKED = np.arange(len(SUB_TIMES))[PICK]


PHASE_AMPLITUDE_PER_SPEED = (
    1.1  # the feet's phase amplitude per m/s of root speed in the locomotion data (1.23 at 0.9-1.3 m/s)
)
KICKSTART = (
    0.8  # fraction of that amplitude the phases are raised to when the trajectory asks for motion the feet do not show
)


def kickstart_phases(phases: np.ndarray, speed: float | np.ndarray) -> np.ndarray:
    """Phase vectors (..., S, 2, 2) raised to the amplitude of walking at ``speed`` (one per leading index) where
    weaker.

    The locomotion data holds almost no starts from standing still (38 of 60,000 sampled rows have a
    standing past and a walking future), so a network shown standing feet and a walking trajectory
    keeps standing. Raising the input phases to the amplitude the data has at the goal speed (feet
    half a cycle apart when they were still) starts the stepping; once the feet move, the network's own
    phases exceed the floor and take over. Rows already above the floor come back untouched.
    The step runs the compiled :func:`fightdemo.kernels.locomotion.kickstart`; this is its reference (tests compare
    them).
    """
    floor = KICKSTART * PHASE_AMPLITUDE_PER_SPEED * np.asarray(speed, dtype=float)[..., None, None]
    s, c = phases[..., 0], phases[..., 1]
    amp = np.sqrt(s * s + c * c)
    weak = amp < floor
    raise_ = (floor > 0.0) & weak.reshape(weak.shape[:-2] + (-1,)).any(axis=-1)[..., None, None]
    if not raise_.any():
        return phases
    ang = np.arctan2(s, c)
    still = amp < 0.25 * floor
    ang[..., 1] = np.where(still[..., 0] & still[..., 1], ang[..., 0] + np.pi, ang[..., 1])
    a = np.maximum(amp, floor)
    raised = np.empty(phases.shape)
    raised[..., 0], raised[..., 1] = a * np.sin(ang), a * np.cos(ang)
    return np.where(raise_[..., None], raised, phases)


DRIVE_P, DRIVE_I = 0.5, 0.3  # governor gains: per (m/s) of velocity error, and per (m/s * s) of its integral
DRIVE_MAX = 1.5  # m/s: the most the governor adds to the goal velocity
DRIVE_MIN_SPEED = 0.3  # m/s of goal speed below which the governor only brakes (stopping, turning on the spot)
PHASE_TRUST = 0.5  # how far each step pulls the integrated phases onto the network's predicted ones
# Phase advance per frame (cycles) of the locomotion data at root speeds (m/s): medians of 60,000 sampled rows.
CADENCE_SPEEDS = (0.2, 0.4, 0.75, 1.1, 1.55, 2.1, 3.0)
CADENCE_DELTAS = (0.0, 0.0286, 0.0303, 0.0303, 0.0323, 0.0417, 0.0417)


def cadence(speed: float | np.ndarray) -> float | np.ndarray:
    """The data's median phase advance per frame at root speed ``speed`` (0 below 0.2 m/s): the floor of a moving
    fighter's phases."""
    c = np.interp(speed, _CADENCE_SPEEDS, _CADENCE_DELTAS)
    return float(c) if np.ndim(c) == 0 else c


_CADENCE_SPEEDS, _CADENCE_DELTAS = np.array(CADENCE_SPEEDS), np.array(CADENCE_DELTAS)


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class LocomotionState:
    """Stick integration and phases of one fighter."""

    facing_goal: float  # world yaw the facing springs towards (integrated stick rotation)
    stick_angle: float | None = None
    facing_rate: float = 0.0
    # The velocity spring's own state (world): it runs towards the stick's goal whatever the character does,
    # so the future trajectory leads the character instead of settling at its current speed.
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    # Speed governor (world m/s): what the network's input trajectory asks for beyond the stick's goal, so the
    # character reaches the goal speed and direction (a PI controller on the root velocity).
    drive: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drive_integral: np.ndarray = field(default_factory=lambda: np.zeros(3))
    phase_history: np.ndarray = field(
        default_factory=lambda: np.zeros((HISTORY, 2, 2))
    )  # present phase of the last 30 frames
    phase_future: np.ndarray = field(default_factory=lambda: np.zeros((FUTURE_SAMPLES - 1, 2, 2)))


def stick_goal(
    state: LocomotionState,
    move: tuple[float, float],
    sprint: bool,
    camera_yaw: float = 0.0,
    speeds: Speeds = DEFAULT_SPEEDS,
) -> tuple[np.ndarray, LocomotionState]:
    """Goal velocity (3,) in world space, and the state with the stick's rotation integrated into the facing goal.

    Tilting moves in the stick's direction (camera frame) without turning; rolling the stick turns
    the facing by the stick's change of angle (clockwise turns right).
    """
    x, y = float(move[0]), float(move[1])
    mag = math.hypot(x, y)
    angle = math.atan2(x, y) if mag >= TURN_ZONE_MIN else None
    goal = state.facing_goal
    if angle is not None and state.stick_angle is not None:
        goal -= wrap_angle(angle - state.stick_angle)
    speed = stick_speed(min(mag, 1.0), sprint, speeds)
    s, c = math.sin(camera_yaw), math.cos(camera_yaw)
    dx, dz = s * y - c * x, c * y + s * x  # forward (sin, 0, cos) * y + right (-cos, 0, sin) * x
    norm = math.hypot(dx, dz)
    velocity = np.array([dx, 0.0, dz]) * (speed / norm) if norm > 1e-9 and speed > 0 else np.zeros(3)
    return velocity, evolve(state, facing_goal=goal, stick_angle=angle)


def spring_trajectory(
    char: CharacterState, state: LocomotionState, goal_velocity: np.ndarray
) -> tuple[np.ndarray, LocomotionState]:
    """Future root samples (7, 8) at now .. +1 s in the current root space, and the state with both springs stepped."""
    roots, states = spring_trajectories([char], [state], [goal_velocity])
    return roots[0], states[0]


def spring_trajectories(
    chars: Sequence[CharacterState],
    states: Sequence[LocomotionState],
    goals: Sequence[np.ndarray],
    to_root: np.ndarray | None = None,
) -> tuple[np.ndarray, list[LocomotionState]]:
    """:func:`spring_trajectory` of several fighters at once: future roots (B, 7, 8) and the stepped states.

    ``to_root``: the fighters' ``rotmat.yaw_matrices(root_yaw)`` if the caller has them. The springs
    (:func:`velocity_spring`, :func:`angle_spring`), the path length and the root space run in one compiled pass
    (:func:`fightdemo.kernels.locomotion.spring_roots`).
    """
    root_pos, root_yaw = batch([c.root_pos for c in chars]), np.array([c.root_yaw for c in chars])
    if to_root is None:
        to_root = rotmat.yaw_matrices(root_yaw)
    y_v, y_a = halflife_to_damping(VELOCITY_HALFLIFE) / 2.0, halflife_to_damping(FACING_HALFLIFE) / 2.0
    roots = np.empty((len(chars), FUTURE_SAMPLES, len(ROOT_FIELDS)))
    vel, acc, rate = kernels.locomotion.spring_roots(
        root_pos,
        root_yaw,
        batch([s.velocity for s in states]),
        batch([s.accel for s in states]),
        batch(list(goals)),
        np.array([s.facing_rate for s in states]),
        np.array([s.facing_goal for s in states]),
        np.array([c.history.length[-1] for c in chars]),
        to_root,
        y_v,
        decay(y_v, SUB_TIMES)[1],
        y_a,
        decay(y_a, SUB_TIMES)[1],
        SUB_TIMES,
        _PICKED,
        roots,
    )
    out = []
    for k, (c, s, goal) in enumerate(zip(chars, states, goals, strict=True)):
        drive, integral = govern(goal, c.history.root_vel[-1], s.drive_integral)
        out.append(
            evolve(s, facing_rate=float(rate[k]), velocity=vel[k], accel=acc[k], drive=drive, drive_integral=integral)
        )
    return roots, out


def govern(
    goal: np.ndarray, actual: np.ndarray, integral: np.ndarray, dt: float = 1.0 / FPS
) -> tuple[np.ndarray, np.ndarray]:
    """The governor's extra velocity (3,) for the network's input trajectory, and its new integral.

    The locomotion network has almost no starts from standstill in its data and settles at its own
    speeds (walking from a stand it shuffles at 0.2 m/s; running it overshoots 2.0 m/s by a quarter);
    asking it for goal + P * error + I * integral of error makes the character's root reach the goal.
    Scalar arithmetic: three components, called every step.
    """
    ex, ez = float(goal[0]) - float(actual[0]), float(goal[2]) - float(actual[2])  # horizontal error; y is never driven
    ix, iy, iz = float(integral[0]), float(integral[1]), float(integral[2])
    if float(np.hypot(goal[0], goal[2])) < DRIVE_MIN_SPEED:  # stopping: brake the remaining speed, forget the integral
        return np.array([DRIVE_P * ex, 0.0, DRIVE_P * ez]), np.array([ix * 0.8, iy * 0.8, iz * 0.8])
    jx, jy, jz = ix + ex * dt, iy + 0.0 * dt, iz + ez * dt
    dx, dy, dz = DRIVE_P * ex + DRIVE_I * jx, DRIVE_P * 0.0 + DRIVE_I * jy, DRIVE_P * ez + DRIVE_I * jz
    n = float(np.hypot(dx, dz))
    if n > DRIVE_MAX:  # clamp, and stop the integral winding up beyond it
        k = DRIVE_MAX / n
        dx, dy, dz = dx * k, dy * k, dz * k
        jx, jy, jz = jx - ex * dt, jy - 0.0 * dt, jz - ez * dt
    return np.array([dx, dy, dz]), np.array([jx, jy, jz])


def driven(future_root: np.ndarray, drive_root: np.ndarray) -> np.ndarray:
    """Future root samples (..., 7, 8) with a constant extra velocity (..., 2: x, z in root space) added; rows without
    drive as given. The step runs the compiled :func:`fightdemo.kernels.locomotion.drive_future`; this is its
    reference."""
    moving = drive_root.any(axis=-1)
    if not moving.any():
        return future_root
    out = future_root.copy()
    out[..., 0:2] += drive_root[..., None, :] * FUTURE_TIMES[:, None]
    out[..., 4:6] += drive_root[..., None, :]
    d = out[..., 1:, 0:2] - out[..., :-1, 0:2]
    dx, dz = d[..., 0], d[..., 1]
    out[..., 1:, 6] = np.add.accumulate(np.sqrt(dx * dx + dz * dz), axis=-1)
    out[..., 0, 6] = 0.0
    return np.where(moving[..., None, None], out, future_root)


def locomotion_input(char: CharacterState, state: LocomotionState, future_root: np.ndarray) -> np.ndarray:
    """The locomotion network's input (float32): trajectory (past from history, future from the springs), key state,
    phases."""
    return locomotion_inputs([char], [state], [future_root])[0]


def locomotion_inputs(
    chars: Sequence[CharacterState],
    states: Sequence[LocomotionState],
    future_roots: np.ndarray,
    to_root: np.ndarray | None = None,
) -> np.ndarray:
    """The locomotion network's input rows (B, input size) of several fighters at once (:func:`locomotion_input`).

    ``future_roots``: (B, 7, 8) from :func:`spring_trajectories`; ``to_root``: the fighters'
    ``rotmat.yaw_matrices(root_yaw)`` if the caller has them. The root spaces, :func:`driven` and
    :func:`kickstart_phases` run compiled (:mod:`fightdemo.kernels`).
    """
    r, hs, b = NOW_ROWS, [c.history for c in chars], len(chars)
    root_pos, root_yaw = batch([c.root_pos for c in chars]), np.array([c.root_yaw for c in chars])
    if to_root is None:
        to_root = rotmat.yaw_matrices(root_yaw)
    past = np.empty((b, PRESENT + 1, len(ROOT_FIELDS)))
    kernels.root_space.root_space(
        batch([h.root_pos[r] for h in hs]),
        batch([h.root_yaw[r] for h in hs]),
        batch([h.root_vel[r] for h in hs]),
        batch([h.length[r] for h in hs]),
        to_root,
        root_pos,
        root_yaw,
        np.array([h.length[-1] for h in hs]),
        past,
    )
    keys = np.empty((b, 1) + hs[0].keys.shape[1:])
    kernels.root_space.keys_root_space(batch([h.keys[-1:] for h in hs]), to_root, root_pos, keys)
    co, si, d = np.cos(root_yaw), np.sin(root_yaw), batch([st.drive for st in states])  # world -> root space (x, z)
    drive = np.stack([co * d[:, 0] - si * d[:, 2], si * d[:, 0] + co * d[:, 2]], axis=1)
    fr = np.asarray(future_roots, dtype=float)
    x = LOCOMOTION_INPUT.empty((b,))
    trajectory = np.empty((b, PRESENT + FUTURE_SAMPLES, len(ROOT_FIELDS)))
    trajectory[:, :PRESENT] = past[:, :-1]
    kernels.locomotion.drive_future(fr, drive, FUTURE_TIMES, trajectory[:, PRESENT:])
    LOCOMOTION_INPUT.set(x, "trajectory", trajectory)
    LOCOMOTION_INPUT.set(x, "state", keys[:, 0])
    ph = batch([st.phase_history for st in states])
    phases = np.concatenate([ph[:, PAST_ROWS], ph[:, -1:], batch([st.phase_future for st in states])], axis=1)
    raised = np.empty(phases.shape)
    speed = np.hypot(fr[:, -1, 4], fr[:, -1, 5])
    kernels.locomotion.kickstart(phases, KICKSTART * PHASE_AMPLITUDE_PER_SPEED * speed, raised)
    LOCOMOTION_INPUT.set(x, "phases", raised)
    return x


def apply_output(y: np.ndarray, state: LocomotionState, future_root: np.ndarray) -> tuple[Series, LocomotionState]:
    """The module's future control series from the network output, and the state with the phases advanced."""
    return apply_outputs(np.asarray(y)[None], [state], [future_root])[0]


def apply_outputs(
    y: np.ndarray, states: Sequence[LocomotionState], future_roots: np.ndarray
) -> list[tuple[Series, LocomotionState]]:
    """:func:`apply_output` for the network's output rows (B, output size) of several fighters at once.

    The root channel's pull onto the springs and the phase update run compiled
    (:func:`fightdemo.kernels.locomotion.pull_root`, :func:`fightdemo.kernels.locomotion.phase_step`).
    """
    y = np.asarray(y, dtype=float)
    b = len(states)
    root = np.ascontiguousarray(y[:, _OUT_ROOT]).reshape((b,) + _ROOT_SHAPE)
    keys = y[:, _OUT_KEYS].reshape((b,) + _KEYS_SHAPE)
    fr = np.asarray(future_roots, dtype=float)
    kernels.locomotion.pull_root(root, fr, TRAJECTORY_TRUST)
    predicted = y[:, _OUT_PHASES].reshape((b,) + _PHASES_SHAPE)
    history = np.empty((b,) + states[0].phase_history.shape)
    kernels.locomotion.phase_step(
        batch([st.phase_history for st in states]),
        np.ascontiguousarray(y[:, _OUT_DELTA][:, : _DELTA_SHAPE[1]]),
        np.ascontiguousarray(predicted[:, 0]),
        np.asarray(cadence(np.hypot(fr[:, -1, 4], fr[:, -1, 5])), dtype=float).reshape(b),
        PHASE_TRUST,
        history,
    )
    return [
        (Series(root[k], keys[k]), evolve(st, phase_history=history[k], phase_future=predicted[k, 1:]))
        for k, st in enumerate(states)
    ]


_OUT_ROOT, _OUT_KEYS, _OUT_PHASES, _OUT_DELTA = (
    LOCOMOTION_OUTPUT.part(n).slice for n in ("control_root", "control_keys", "phases", "phase_delta")
)
_ROOT_SHAPE, _KEYS_SHAPE, _PHASES_SHAPE, _DELTA_SHAPE = (
    LOCOMOTION_OUTPUT.part(n).shape for n in ("control_root", "control_keys", "phases", "phase_delta")
)
assert len(KEY_JOINTS) == LOCOMOTION_INPUT.part("state").shape[0]
