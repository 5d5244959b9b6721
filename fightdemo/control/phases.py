"""Local motion phases of the feet (Starke et al. 2020), the locomotion module's gating input.

Per foot: the phase advances linearly 0 -> 1 between consecutive contact onsets (wrapping); where
the foot rests longer than a step (idle) the phase holds. Each phase is encoded as a 2D vector
amplitude * (sin 2 pi p, cos 2 pi p), the amplitude being the foot's smoothed speed, so standing
still is the origin.
"""

from __future__ import annotations

import numpy as np

from fightdemo.features import smooth

MAX_CYCLE = 45  # frames: a longer gap between two onsets is a rest, not a step (1.5 s)
AMPLITUDE_SIGMA = 10.0  # frames of Gaussian smoothing on the foot speed (a walking step is ~30 frames)


def foot_phase(contact: np.ndarray, max_cycle: int = MAX_CYCLE) -> np.ndarray:
    """Phase in [0, 1) per frame from one foot's binary contacts (T,)."""
    t = len(contact)
    c = np.asarray(contact, bool)
    onsets = np.flatnonzero(c[1:] & ~c[:-1]) + 1
    phase = np.zeros(t)
    if len(onsets) < 2:
        return phase
    steps = np.diff(onsets)
    for a, b, n in zip(onsets[:-1], onsets[1:], steps, strict=True):
        if n <= max_cycle:
            phase[a:b] = np.arange(n) / n
        else:
            phase[a:b] = phase[a - 1] if a > 0 else 0.0
    first, last = onsets[0], onsets[-1]
    if steps[0] <= max_cycle:
        phase[:first] = ((np.arange(first) - first) / steps[0]) % 1.0
    if steps[-1] <= max_cycle:
        tail = np.arange(t - last)
        moving = tail < steps[-1]  # extrapolate at most one more step, then hold
        phase[last:] = np.where(moving, tail / steps[-1], phase[last - 1]) % 1.0
    return phase


def phase_vectors(phase: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """(..., 2) vectors amplitude * (sin 2 pi p, cos 2 pi p)."""
    a = 2 * np.pi * phase
    return amplitude[..., None] * np.stack([np.sin(a), np.cos(a)], axis=-1)


def phase_delta(phase: np.ndarray) -> np.ndarray:
    """Phase advance per frame in cycles, wrapped to [0, 1); the last frame repeats the one before."""
    d = np.empty_like(phase)
    d[:-1] = (phase[1:] - phase[:-1]) % 1.0
    d[-1:] = d[-2:-1] if len(phase) > 1 else 0.0
    return d


def feet_phases(contacts: np.ndarray, foot_speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phases (T, 2), amplitudes (T, 2) and per-frame deltas (T, 2) of both feet."""
    phase = np.stack([foot_phase(contacts[:, k]) for k in range(contacts.shape[1])], axis=1)
    amp = smooth(np.asarray(foot_speed, float), AMPLITUDE_SIGMA)
    delta = np.stack([phase_delta(phase[:, k]) for k in range(phase.shape[1])], axis=1)
    return phase, amp, delta


def advance(
    vectors: np.ndarray, delta: np.ndarray, predicted: np.ndarray, trust: float | np.ndarray = 0.5
) -> np.ndarray:
    """Integrate phase vectors (2, 2) by predicted deltas (2,) and pull them towards the predicted vectors.

    The angle is the current one rotated by the delta, blended with the predicted angle by ``trust``;
    the amplitude is the predicted one. A phase that only ever comes from the network keeps stepping
    in sync with the feet it generates.
    """
    ang_now = np.arctan2(vectors[..., 0], vectors[..., 1]) + 2 * np.pi * delta
    ang_pred = np.arctan2(predicted[..., 0], predicted[..., 1])
    diff = (ang_pred - ang_now + np.pi) % (2 * np.pi) - np.pi
    ang = ang_now + trust * diff
    ps, pc = predicted[..., 0], predicted[..., 1]
    amp = np.sqrt(ps * ps + pc * pc)
    out = np.empty(ang.shape + (2,))
    out[..., 0], out[..., 1] = amp * np.sin(ang), amp * np.cos(ang)
    return out
