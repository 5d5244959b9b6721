"""Training pairs of the locomotion module (paper appendix A.1) from locomotion clips."""

from __future__ import annotations

import numpy as np

from fightdemo.control.phases import feet_phases, phase_vectors
from fightdemo.features import KEY_INDEX, OFFSETS, Frames, control_series, pose, world_frames
from fightdemo.layout import FUTURE_SAMPLES, LOCOMOTION_INPUT, LOCOMOTION_OUTPUT, PHASE_FEET, PRESENT
from fightdemo.mocap.motion import Motion
from fightdemo.skeleton import CANONICAL

LABELS = ("walk", "run", "turn", "idle")
FOOT_INDEX = np.array([CANONICAL.index(n) for n in PHASE_FEET])
CONTACT_FEET = np.array([0, 1])  # Foot_L, Foot_R in CONTACT_JOINTS order


def clip_phases(f: Frames) -> tuple[np.ndarray, np.ndarray]:
    """Phase vectors (T, 2, 2) and phase deltas (T, 2) of both feet of a clip."""
    speed = np.linalg.norm(f.vel[:, FOOT_INDEX], axis=-1)
    phase, amp, delta = feet_phases(f.contacts[:, CONTACT_FEET], speed)
    return phase_vectors(phase, amp), delta


def locomotion_pairs(m: Motion) -> tuple[np.ndarray, np.ndarray]:
    """X (T-1, locomotion input) and Y (T-1, locomotion output) of a clip, float32.

    Row i: root trajectory around i, key-joint state at i and phases around i, all in the root space
    of frame i; target: the future half of C_{i+1} (same root space, as the generator reads it), the
    future phase vectors of frame i+1 and the per-frame advance into each of those samples (so the first
    advances the phase of frame i to i+1, as the runtime integrates it).
    """
    f = world_frames(m)
    vectors, delta = clip_phases(f)
    i = np.arange(f.frames - 1)
    traj, _ = control_series(f, i, i)
    root, keys = control_series(f, i + 1, i)
    now = np.clip(i[:, None] + OFFSETS[None], 0, f.frames - 1)
    nxt = np.clip(i[:, None] + 1 + OFFSETS[None, PRESENT : PRESENT + FUTURE_SAMPLES], 0, f.frames - 1)
    x = LOCOMOTION_INPUT.empty((len(i),))
    LOCOMOTION_INPUT.set(x, "trajectory", traj)
    LOCOMOTION_INPUT.set(x, "state", pose(f, i)[:, KEY_INDEX])
    LOCOMOTION_INPUT.set(x, "phases", vectors[now])
    y = LOCOMOTION_OUTPUT.empty((len(i),))
    LOCOMOTION_OUTPUT.set(y, "control_root", root[:, PRESENT : PRESENT + FUTURE_SAMPLES])
    LOCOMOTION_OUTPUT.set(y, "control_keys", keys[:, PRESENT : PRESENT + FUTURE_SAMPLES])
    LOCOMOTION_OUTPUT.set(y, "phases", vectors[nxt])
    LOCOMOTION_OUTPUT.set(
        y, "phase_delta", delta[nxt - 1]
    )  # the advance *into* each sample: delta[0] takes frame i to i+1
    return x, y
