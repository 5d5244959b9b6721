"""The locomotion module's stage: the velocity and facing springs' future roots, the governor's drive, the phases'
kick-start and update, the output root pulled onto the springs.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fightdemo.kernels.root_space import root_space


@njit(cache=True)
def spring_roots(
    root_pos, root_yaw, vel, acc, goal, rate, facing_goal, length_now, to_root, y_v, e_v, y_a, e_a, t, pick, out
):  # pragma: no cover
    """``locomotion.spring_trajectories``' arithmetic: both springs at the sub-times ``t`` (S,) (``e_v``, ``e_a``:
    exp(-y t) of the velocity and facing springs), the path length along the positions, and the samples ``pick``
    into the root space -> ``out`` (B, len(pick), 8). Returns the springs' state one frame on: velocity (B, 3),
    acceleration (B, 3), facing rate (B,)."""
    nb, ns = root_pos.shape[0], t.shape[0]
    pos = np.empty((ns, 3))
    vel1, acc1, rate1 = np.empty((nb, 3)), np.empty((nb, 3)), np.empty(nb)
    samples = pick.shape[0]
    sp, syaw, svel, slen = (
        np.empty((1, samples, 3)),
        np.empty((1, samples)),
        np.empty((1, samples, 3)),
        np.empty((1, samples)),
    )
    for b in range(nb):
        for j in range(3):
            j0 = vel[b, j] - goal[b, j]
            j1 = acc[b, j] + j0 * y_v
            for i in range(ns):
                e, ti = e_v[i], t[i]
                pos[i, j] = (
                    e * ((-j1) / (y_v * y_v) + (-j0 - j1 * ti) / y_v)
                    + j1 / (y_v * y_v)
                    + j0 / y_v
                    + goal[b, j] * ti
                    + root_pos[b, j]
                )
            vel1[b, j] = e_v[1] * (j0 + j1 * t[1]) + goal[b, j]
            acc1[b, j] = e_v[1] * (acc[b, j] - j1 * y_v * t[1])
            for s in range(samples):
                i = pick[s]
                sp[0, s, j] = pos[i, j]
                svel[0, s, j] = e_v[i] * (j0 + j1 * t[i]) + goal[b, j]
        a = root_yaw[b]
        g = a + (facing_goal[b] - a + math.pi) % (2 * math.pi) - math.pi
        j0 = a - g
        j1 = rate[b] + j0 * y_a
        rate1[b] = e_a[1] * (rate[b] - j1 * y_a * t[1])
        steps, s = 0.0, 0
        for i in range(ns):
            if i > 0:
                dx, dy, dz = pos[i, 0] - pos[i - 1, 0], pos[i, 1] - pos[i - 1, 1], pos[i, 2] - pos[i - 1, 2]
                steps += math.sqrt(dx * dx + dy * dy + dz * dz)
            if s < samples and pick[s] == i:
                syaw[0, s] = e_a[i] * (j0 + j1 * t[i]) + g
                slen[0, s] = length_now[b] + steps
                s += 1
        root_space(
            sp,
            syaw,
            svel,
            slen,
            to_root[b : b + 1],
            root_pos[b : b + 1],
            root_yaw[b : b + 1],
            length_now[b : b + 1],
            out[b : b + 1],
        )
    return vel1, acc1, rate1


@njit(cache=True)
def drive_future(future_root, drive, times, out):  # pragma: no cover
    """``locomotion.driven``: future root samples (B, S, 8) with the extra velocity ``drive`` (B, 2, root space) ->
    ``out``; rows without drive copied as they are."""
    for b in range(future_root.shape[0]):
        out[b] = future_root[b]
        if drive[b, 0] == 0.0 and drive[b, 1] == 0.0:
            continue
        for s in range(future_root.shape[1]):
            for j in range(2):
                out[b, s, j] += drive[b, j] * times[s]
                out[b, s, 4 + j] += drive[b, j]
        out[b, 0, 6] = 0.0
        total = 0.0
        for s in range(1, future_root.shape[1]):
            dx, dz = out[b, s, 0] - out[b, s - 1, 0], out[b, s, 1] - out[b, s - 1, 1]
            total += math.sqrt(dx * dx + dz * dz)
            out[b, s, 6] = total


@njit(cache=True)
def kickstart(phases, floor, out):  # pragma: no cover
    """``locomotion.kickstart_phases``: phase vectors (B, S, 2, 2) raised to the amplitude ``floor`` (B,) where any
    of a row's is weaker -> ``out``."""
    for b in range(phases.shape[0]):
        out[b] = phases[b]
        f = floor[b]
        if not f > 0.0:
            continue
        weak = False
        for s in range(phases.shape[1]):
            for k in range(2):
                sn, cs = phases[b, s, k, 0], phases[b, s, k, 1]
                if math.sqrt(sn * sn + cs * cs) < f:
                    weak = True
        if not weak:
            continue
        for s in range(phases.shape[1]):
            amp = np.empty(2)
            ang = np.empty(2)
            for k in range(2):
                sn, cs = phases[b, s, k, 0], phases[b, s, k, 1]
                amp[k] = math.sqrt(sn * sn + cs * cs)
                ang[k] = math.atan2(sn, cs)
            if amp[0] < 0.25 * f and amp[1] < 0.25 * f:
                ang[1] = ang[0] + math.pi
            for k in range(2):
                a = max(amp[k], f)
                out[b, s, k, 0] = a * math.sin(ang[k])
                out[b, s, k, 1] = a * math.cos(ang[k])


@njit(cache=True)
def advance_phases(vectors, delta, predicted, trust, out):  # pragma: no cover
    """``phases.advance`` of (B, 2, 2) vectors by deltas (B, 2), pulled ``trust`` (B, 2) onto ``predicted``."""
    for b in range(vectors.shape[0]):
        for k in range(2):
            now = math.atan2(vectors[b, k, 0], vectors[b, k, 1]) + 2 * math.pi * delta[b, k]
            ps, pc = predicted[b, k, 0], predicted[b, k, 1]
            diff = (math.atan2(ps, pc) - now + math.pi) % (2 * math.pi) - math.pi
            ang = now + trust[b, k] * diff
            amp = math.sqrt(ps * ps + pc * pc)
            out[b, k, 0] = amp * math.sin(ang)
            out[b, k, 1] = amp * math.cos(ang)


@njit(cache=True)
def pull_root(root, future_root, trust):  # pragma: no cover
    """``locomotion.apply_outputs``' root channel, in place: position, direction and velocity (B, S, 0:6) pulled
    ``trust`` of the way onto the spring trajectory ``future_root``, the direction made unit again."""
    for b in range(root.shape[0]):
        for s in range(root.shape[1]):
            for j in range(6):
                root[b, s, j] = (1 - trust) * root[b, s, j] + trust * future_root[b, s, j]
            n = max(math.sqrt(root[b, s, 2] * root[b, s, 2] + root[b, s, 3] * root[b, s, 3]), 1e-9)
            root[b, s, 2] /= n
            root[b, s, 3] /= n


@njit(cache=True)
def phase_step(history, delta, predicted, floor, trust, out):  # pragma: no cover
    """The phases one frame on: ``out`` (B, H, 2, 2) is ``history`` less its oldest row, plus the present phase
    advanced by ``delta`` (B, 2) and pulled ``trust`` onto ``predicted`` (B, 2, 2) (:func:`advance_phases`); a foot
    whose predicted delta is below the cadence ``floor`` (B,) integrates the floor alone (trust 0)."""
    nb, h = history.shape[0], history.shape[1]
    d, t = np.empty((nb, 2)), np.empty((nb, 2))
    for b in range(nb):
        out[b, : h - 1] = history[b, 1:]
        for k in range(2):
            slow = delta[b, k] < floor[b]
            d[b, k] = floor[b] if slow else delta[b, k]
            t[b, k] = 0.0 if slow else trust
    advance_phases(history[:, h - 1], d, predicted, t, out[:, h - 1])
