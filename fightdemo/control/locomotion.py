"""Locomotion module at runtime (paper appendix A.1, section 8's stick mapping).

The left stick gives a goal velocity in the camera's frame and, when it is rolled, an integrated
turn of the facing; critically damped springs turn those into the future root trajectory; the
locomotion network reads that trajectory with the character's key-joint state and the feet's local
motion phases, and returns the future control series and the phase update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from fightdemo.character import CharacterState
from fightdemo.control.phases import advance
from fightdemo.control.spring import DEFAULT_SPEEDS, Speeds, angle_spring, stick_speed, velocity_spring
from fightdemo.layering import Series, history_in_root_space
from fightdemo.layout import FPS, FUTURE_SAMPLES, LOCOMOTION_INPUT, LOCOMOTION_OUTPUT, PRESENT, WINDOW_STEP
from fightdemo.skeleton import KEY_JOINTS

HISTORY = PRESENT * WINDOW_STEP + 1  # frames of history kept: i-30 .. i, as the character's
PAST_ROWS = np.arange(PRESENT) * WINDOW_STEP  # history rows (oldest first) of the past samples i-30, i-25, ..., i-5
FUTURE_TIMES = np.arange(FUTURE_SAMPLES) * WINDOW_STEP / FPS  # 0 .. 1 s
TURN_ZONE_MIN = 0.2  # stick tilt from which its rotation counts as turning
VELOCITY_HALFLIFE = 0.25  # s
FACING_HALFLIFE = 0.2  # s
TRAJECTORY_TRUST = 0.5  # how much the output root channel is pulled onto the spring trajectory
SUB_TIMES = np.arange(FUTURE_SAMPLES * WINDOW_STEP - WINDOW_STEP + 1) / FPS  # every frame of the next second
PICK = np.arange(FUTURE_SAMPLES) * WINDOW_STEP  # the samples of the series among SUB_TIMES
NOW_ROWS = np.append(PAST_ROWS, HISTORY - 1)  # past samples then the present frame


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
    phase_history: np.ndarray = field(default_factory=lambda: np.zeros((HISTORY, 2, 2)))  # present phase of the last 30 frames
    phase_future: np.ndarray = field(default_factory=lambda: np.zeros((FUTURE_SAMPLES - 1, 2, 2)))


def stick_goal(state: LocomotionState, move: tuple[float, float], sprint: bool, camera_yaw: float = 0.0,
               speeds: Speeds = DEFAULT_SPEEDS) -> tuple[np.ndarray, LocomotionState]:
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
    return velocity, replace(state, facing_goal=goal, stick_angle=angle)


def spring_trajectory(char: CharacterState, state: LocomotionState, goal_velocity: np.ndarray
                      ) -> tuple[np.ndarray, LocomotionState]:
    """Future root samples (7, 8) at now .. +1 s in the current root space, and the state with both springs stepped."""
    h = char.history
    pos, vel, acc = velocity_spring(char.root_pos, state.velocity, state.accel, goal_velocity, VELOCITY_HALFLIFE, SUB_TIMES)
    yaw, rate = angle_spring(char.root_yaw, state.facing_rate, state.facing_goal, FACING_HALFLIFE, SUB_TIMES)
    d = pos[1:] - pos[:-1]
    steps = np.concatenate([[0.0], np.cumsum(np.sqrt(np.sum(d * d, axis=-1)))])
    length_now = float(h.length[-1])
    root, _ = history_in_root_space(pos[PICK], yaw[PICK], vel[PICK], length_now + steps[PICK], None, char.root_pos, char.root_yaw, length_now)
    step = 1  # SUB_TIMES[1] is one frame ahead
    return root, replace(state, facing_rate=float(rate[step]), velocity=vel[step], accel=acc[step])


def locomotion_input(char: CharacterState, state: LocomotionState, future_root: np.ndarray) -> np.ndarray:
    """The locomotion network's input (float32): trajectory (past from history, future from the springs), key state, phases."""
    h, r = char.history, NOW_ROWS
    past, keys = history_in_root_space(h.root_pos[r], h.root_yaw[r], h.root_vel[r], h.length[r], h.keys[-1:],
                                       char.root_pos, char.root_yaw, float(h.length[-1]))
    x = LOCOMOTION_INPUT.empty()
    LOCOMOTION_INPUT.set(x, "trajectory", np.concatenate([past[:-1], future_root]))
    LOCOMOTION_INPUT.set(x, "state", keys[0])
    phases = np.concatenate([state.phase_history[PAST_ROWS], state.phase_history[-1:], state.phase_future])
    LOCOMOTION_INPUT.set(x, "phases", phases)
    return x


def apply_output(y: np.ndarray, state: LocomotionState, future_root: np.ndarray) -> tuple[Series, LocomotionState]:
    """The module's future control series from the network output, and the state with the phases advanced."""
    root = np.array(LOCOMOTION_OUTPUT.get(y, "control_root"), dtype=float)
    keys = np.array(LOCOMOTION_OUTPUT.get(y, "control_keys"), dtype=float)
    root[:, :6] = (1 - TRAJECTORY_TRUST) * root[:, :6] + TRAJECTORY_TRUST * future_root[:, :6]
    d = root[:, 2:4]
    root[:, 2:4] = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    predicted = np.array(LOCOMOTION_OUTPUT.get(y, "phases"), dtype=float)
    delta = np.array(LOCOMOTION_OUTPUT.get(y, "phase_delta"), dtype=float)
    present = advance(state.phase_history[-1], delta[0], predicted[0])
    history = np.concatenate([state.phase_history[1:], present[None]])
    return Series(root, keys), replace(state, phase_history=history, phase_future=predicted[1:])


assert len(KEY_JOINTS) == LOCOMOTION_INPUT.part("state").shape[0]
