"""Compiled kernels (numba, compile cache on disk) for the step's stages that numpy runs as many small array
operations: the locomotion module's springs, root spaces and phases, the generator input's past samples, and the
character update (world axes, bone swing, FK, leg IK, quaternions).

No fastmath: every kernel is IEEE double arithmetic. ``rotate`` does numpy's operations in numpy's order, bit for
bit; the others compute the numpy code's formulas in a natural order (a 3-term sum where numpy's BLAS product may
fuse multiply-adds, libm's sin/cos/atan2), so their last bits may differ. Those that build network inputs are
rounded to float32 anyway (the showcase's motion stayed bit for bit the same); the character update moved the
showcase's joints by at most 8.2e-9 m (``fightdemo/evals/motion_diff.py``). tests/test_kernels.py compares every
kernel with the numpy code it replaced.

The first run compiles them (:mod:`fightdemo.warmup` does it ahead of the first step, with a line saying so) and
writes the cache next to this file (``__pycache__``, or ``NUMBA_CACHE_DIR`` where the package is read-only); later
runs load it.
"""

from __future__ import annotations

import math
import os

import numpy as np

# LLVM's optimisation level 1 instead of numba's default 3: the kernels are short loops over small arrays that O3's
# vectorising and unrolling does not speed up, while it makes the first start compile for longer. Measured here (an
# empty cache, one process): 14.8 s at O3, 10.4 s at O1, the showcase's motion hash the same and its step time within
# the run-to-run spread (1.66-2.05 ms at O3, 1.44-2.12 at O1). Only where numba is not imported yet, and not over a
# NUMBA_OPT the user set.
os.environ.setdefault("NUMBA_OPT", "1")
from numba import guvectorize, njit  # noqa: E402


@guvectorize(
    ["void(float64[:], float64[:], float64[:])"],
    "(q),(v)->(v)",
    cache=True,
    nopython=True,
)
def rotate(q, v, out):  # pragma: no cover - compiled
    """``quat.rotate``: v + w t + u x t with t = 2 (u x v), u the vector part of q (w, x, y, z)."""
    w, u0, u1, u2 = q[0], q[1], q[2], q[3]
    v0, v1, v2 = v[0], v[1], v[2]
    t0 = 2.0 * (u1 * v2 - u2 * v1)
    t1 = 2.0 * (u2 * v0 - u0 * v2)
    t2 = 2.0 * (u0 * v1 - u1 * v0)
    out[0] = v0 + w * t0 + (u1 * t2 - u2 * t1)
    out[1] = v1 + w * t1 + (u2 * t0 - u0 * t2)
    out[2] = v2 + w * t2 + (u0 * t1 - u1 * t0)


# ---------------------------------------------------------------------------------------------- root spaces


@njit(cache=True)
def root_space(root_pos, root_yaw, root_vel, length, to_root, origin, yaw, length_now, out):  # pragma: no cover
    """``layering.history_in_root_space``'s root channel: samples (B, N, ...) world -> ``out`` (B, N, 8) in the root
    spaces (origin (B, 3), yaw (B,), ``to_root`` = ``rotmat.yaw_matrices(yaw)``)."""
    for b in range(root_pos.shape[0]):
        m = to_root[b]
        for i in range(root_pos.shape[1]):
            d0, d1, d2 = (
                root_pos[b, i, 0] - origin[b, 0],
                root_pos[b, i, 1] - origin[b, 1],
                root_pos[b, i, 2] - origin[b, 2],
            )
            v0, v1, v2 = root_vel[b, i, 0], root_vel[b, i, 1], root_vel[b, i, 2]
            ang = root_yaw[b, i] - yaw[b]
            out[b, i, 0] = d0 * m[0, 0] + d1 * m[1, 0] + d2 * m[2, 0]
            out[b, i, 1] = d0 * m[0, 2] + d1 * m[1, 2] + d2 * m[2, 2]
            out[b, i, 2] = math.sin(ang)
            out[b, i, 3] = math.cos(ang)
            out[b, i, 4] = v0 * m[0, 0] + v1 * m[1, 0] + v2 * m[2, 0]
            out[b, i, 5] = v0 * m[0, 2] + v1 * m[1, 2] + v2 * m[2, 2]
            out[b, i, 6] = length[b, i] - length_now[b]
            out[b, i, 7] = ang


@njit(cache=True)
def keys_root_space(keys, to_root, origin, out):  # pragma: no cover
    """``history_in_root_space``'s key channels: world POS/FWD/UP/VEL rows (B, N, K, 12) -> ``out`` in the root
    spaces (positions relative to ``origin`` (B, 3), all four vectors rotated by ``to_root`` (B, 3, 3))."""
    for b in range(keys.shape[0]):
        m = to_root[b]
        for i in range(keys.shape[1]):
            for k in range(keys.shape[2]):
                for part in range(4):
                    o = 3 * part
                    x, y, z = keys[b, i, k, o], keys[b, i, k, o + 1], keys[b, i, k, o + 2]
                    if part == 0:
                        x, y, z = x - origin[b, 0], y - origin[b, 1], z - origin[b, 2]
                    for j in range(3):
                        out[b, i, k, o + j] = x * m[0, j] + y * m[1, j] + z * m[2, j]


# ---------------------------------------------------------------------------------------------- locomotion module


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


# ---------------------------------------------------------------------------------------------- character update


@njit(cache=True)
def _axes(fx, fy, fz, ux, uy, uz, out):  # pragma: no cover
    """``rotmat.axes_matrix`` of one frame into ``out`` (3, 3): columns (up x fwd, up, fwd) after Gram-Schmidt."""
    n = max(math.sqrt(fx * fx + fy * fy + fz * fz), 1e-12)
    f0, f1, f2 = fx / n, fy / n, fz / n
    d = ux * f0 + uy * f1 + uz * f2
    u0, u1, u2 = ux - f0 * d, uy - f1 * d, uz - f2 * d
    n = max(math.sqrt(u0 * u0 + u1 * u1 + u2 * u2), 1e-12)
    u0, u1, u2 = u0 / n, u1 / n, u2 / n
    out[0, 0], out[0, 1], out[0, 2] = u1 * f2 - u2 * f1, u0, f0
    out[1, 0], out[1, 1], out[1, 2] = u2 * f0 - u0 * f2, u1, f1
    out[2, 0], out[2, 1], out[2, 2] = u0 * f1 - u1 * f0, u2, f2


@njit(cache=True)
def _swing(a, b, weight, out):  # pragma: no cover
    """``rotmat.swing``: the rotation (3, 3) turning direction ``a`` ``weight`` of the way onto ``b`` (Rodrigues)."""
    na = max(math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), 1e-12)
    nb = max(math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]), 1e-12)
    a0, a1, a2 = a[0] / na, a[1] / na, a[2] / na
    b0, b1, b2 = b[0] / nb, b[1] / nb, b[2] / nb
    x, y, z = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    s, c = math.sqrt(x * x + y * y + z * z), a0 * b0 + a1 * b1 + a2 * b2
    if s < 1e-9 and c < 0:  # opposite: about an axis orthogonal to a
        o0, o1 = (1.0, 0.0) if abs(a0) < 0.9 else (0.0, 1.0)
        x, y, z = a1 * 0.0 - a2 * o1, a2 * o0 - a0 * 0.0, a0 * o1 - a1 * o0
        s = math.sqrt(x * x + y * y + z * z)
        theta = math.atan2(0.0, c) * weight
    else:
        theta = math.atan2(s, c) * weight
    k = max(s, 1e-300)
    x, y, z = x / k, y / k, z / k
    sn, oc = math.sin(theta), 1.0 - math.cos(theta)
    # I + sin K + (1 - cos) K K, K = [[0, -z, y], [z, 0, -x], [-y, x, 0]]
    out[0, 0] = 1.0 + oc * (-z * z - y * y)
    out[0, 1] = -sn * z + oc * (y * x)
    out[0, 2] = sn * y + oc * (z * x)
    out[1, 0] = sn * z + oc * (x * y)
    out[1, 1] = 1.0 + oc * (-z * z - x * x)
    out[1, 2] = -sn * x + oc * (z * y)
    out[2, 0] = -sn * y + oc * (x * z)
    out[2, 1] = sn * x + oc * (y * z)
    out[2, 2] = 1.0 + oc * (-y * y - x * x)


@njit(cache=True)
def _matmul3(r, m):  # pragma: no cover
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = r[i, 0] * m[0, j] + r[i, 1] * m[1, j] + r[i, 2] * m[2, j]
    return out


@njit(cache=True)
def character_pose(
    pred, root_pos, root_yaw, update, parents, offsets, swung, swing, key_index, m, pos, wpos, world, keys
):  # pragma: no cover
    """``character.update_many`` up to the foot locks, for every character: the root update (dx, dz, dyaw per
    character in ``update`` (B, 3)), the predicted pose (B, 21, 12, root space) into world axes (``world`` (B, 21, 4,
    3): position relative to the root, forward, up, velocity; ``wpos`` the positions), global rotation matrices
    ``m`` from the axes, every single-child bone in ``swung`` swung ``swing`` of the way onto the bone between the
    predicted positions, and FK from the hips (``pos``, exact bone lengths). ``keys`` (B, K, 12): the key joints'
    predicted world samples. Returns the new roots (B, 3) and yaws (B,)."""
    nb, nj = pred.shape[0], pred.shape[1]
    new_pos, new_yaw = np.empty((nb, 3)), np.empty(nb)
    rot, a, b = np.empty((3, 3)), np.empty(3), np.empty(3)
    for c in range(nb):
        co, sn = math.cos(root_yaw[c]), math.sin(root_yaw[c])
        dx, dz = update[c, 0], update[c, 1]
        x, z = root_pos[c, 0] + co * dx + sn * dz, root_pos[c, 2] - sn * dx + co * dz
        yaw = root_yaw[c] + update[c, 2]
        new_pos[c, 0], new_pos[c, 1], new_pos[c, 2], new_yaw[c] = x, 0.0, z, yaw
        co, sn = math.cos(yaw), math.sin(yaw)
        for j in range(nj):
            for part in range(4):
                p0, p1, p2 = pred[c, j, 3 * part], pred[c, j, 3 * part + 1], pred[c, j, 3 * part + 2]
                world[c, j, part, 0] = p0 * co + p2 * sn
                world[c, j, part, 1] = p1
                world[c, j, part, 2] = -p0 * sn + p2 * co
            wpos[c, j, 0], wpos[c, j, 1], wpos[c, j, 2] = (
                world[c, j, 0, 0] + x,
                world[c, j, 0, 1],
                world[c, j, 0, 2] + z,
            )
            w = world[c, j]
            _axes(w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1], w[2, 2], m[c, j])
        for i in range(key_index.shape[0]):
            j = key_index[i]
            for e in range(3):
                keys[c, i, e] = wpos[c, j, e]
                keys[c, i, 3 + e] = m[c, j, e, 2]
                keys[c, i, 6 + e] = m[c, j, e, 1]
                keys[c, i, 9 + e] = world[c, j, 3, e]
        if swing:
            for i in range(swung.shape[0]):
                j = swung[i]
                mj = m[c, j]
                for e in range(3):
                    a[e] = mj[e, 0] * offsets[j + 1, 0] + mj[e, 1] * offsets[j + 1, 1] + mj[e, 2] * offsets[j + 1, 2]
                    b[e] = wpos[c, j + 1, e] - wpos[c, j, e]
                _swing(a, b, swing, rot)
                m[c, j] = _matmul3(rot, mj)
        pos[c, 0] = wpos[c, 0]
        for j in range(1, nj):
            p, mp = parents[j], m[c, parents[j]]
            for e in range(3):
                pos[c, j, e] = pos[c, p, e] + (
                    mp[e, 0] * offsets[j, 0] + mp[e, 1] * offsets[j, 1] + mp[e, 2] * offsets[j, 2]
                )
    return new_pos, new_yaw


@njit(cache=True)
def quaternions(m, out):  # pragma: no cover
    """``quat.from_matrix`` of rotation matrices (N, 3, 3) into ``out`` (N, 4): Shepperd's candidate with the largest
    diagonal term (first on ties), unit, w >= 0."""
    q = np.empty(4)
    for n in range(m.shape[0]):
        r = m[n]
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        pick, best = 0, tr
        for k in range(3):
            if r[k, k] > best:
                pick, best = k + 1, r[k, k]
        if pick == 0:
            q[0], q[1], q[2], q[3] = (
                1.0 + r[0, 0] + r[1, 1] + r[2, 2],
                r[2, 1] - r[1, 2],
                r[0, 2] - r[2, 0],
                r[1, 0] - r[0, 1],
            )
        elif pick == 1:
            q[0], q[1], q[2], q[3] = (
                r[2, 1] - r[1, 2],
                1.0 + r[0, 0] - r[1, 1] - r[2, 2],
                r[0, 1] + r[1, 0],
                r[0, 2] + r[2, 0],
            )
        elif pick == 2:
            q[0], q[1], q[2], q[3] = (
                r[0, 2] - r[2, 0],
                r[0, 1] + r[1, 0],
                1.0 - r[0, 0] + r[1, 1] - r[2, 2],
                r[1, 2] + r[2, 1],
            )
        else:
            q[0], q[1], q[2], q[3] = (
                r[1, 0] - r[0, 1],
                r[0, 2] + r[2, 0],
                r[1, 2] + r[2, 1],
                1.0 - r[0, 0] - r[1, 1] + r[2, 2],
            )
        s = math.copysign(1.0 / max(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), 1e-12), q[0])
        for k in range(4):
            out[n, k] = q[k] * s


@njit(cache=True)
def _unit(x, y, z):  # pragma: no cover
    n = math.sqrt(x * x + y * y + z * z)
    d = max(n, 1e-12)
    return x / d, y / d, z / d, n


@njit(cache=True)
def _two_bone(a, c, l1, l2, t, pole, hint):  # pragma: no cover
    """``ik.two_bone_floats``: the new middle and end joints (3,) of a chain a-b-c reaching for ``t``."""
    u0, u1, u2 = t[0] - a[0], t[1] - a[1], t[2] - a[2]
    d0 = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if d0 < 1e-9:
        u0, u1, u2, _ = _unit(c[0] - a[0], c[1] - a[1], c[2] - a[2])
    else:
        n = max(d0, 1e-12)
        u0, u1, u2 = u0 / n, u1 / n, u2 / n
    d = min(max(d0, abs(l1 - l2)), l1 + l2)
    p = pole[0] * u0 + pole[1] * u1 + pole[2] * u2
    v0, v1, v2 = pole[0] - u0 * p, pole[1] - u1 * p, pole[2] - u2 * p
    nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if nv < 1e-6:  # straight along the target line: bend towards the hint, else any perpendicular
        p = hint[0] * u0 + hint[1] * u1 + hint[2] * u2
        v0, v1, v2, nv = _unit(hint[0] - u0 * p, hint[1] - u1 * p, hint[2] - u2 * p)
        if nv < 1e-6:
            o0, o1 = (1.0, 0.0) if abs(u0) < 0.9 else (0.0, 1.0)
            p = o0 * u0 + o1 * u1
            v0, v1, v2, nv = _unit(o0 - u0 * p, o1 - u1 * p, 0.0 - u2 * p)
    else:
        n = max(nv, 1e-12)
        v0, v1, v2 = v0 / n, v1 / n, v2 / n
    cos_a = min(max((l1 * l1 + d * d - l2 * l2) / max(2 * l1 * d, 1e-12), -1.0), 1.0)
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    b_new = np.empty(3)
    c_new = np.empty(3)
    b_new[0] = a[0] + l1 * (cos_a * u0 + sin_a * v0)
    b_new[1] = a[1] + l1 * (cos_a * u1 + sin_a * v1)
    b_new[2] = a[2] + l1 * (cos_a * u2 + sin_a * v2)
    c_new[0], c_new[1], c_new[2] = a[0] + d * u0, a[1] + d * u1, a[2] + d * u2
    return b_new, c_new


@njit(cache=True)
def solve_legs(m, pos, targets, lift, first, toe_offsets, ankle_height, toe_height):  # pragma: no cover
    """``character._solve_legs``: two-bone IK of every character's legs (joints ``first`` + 4 * side: upper, lower,
    foot, toes; ``toe_offsets`` (2, 3) the toes' bones) to ``targets`` (B, 2, 3), ankles and toes kept ``lift`` (B, 2)
    above their floor heights; the feet keep their global rotations, the upper and lower legs swing onto their new
    bones. In place."""
    rot, t = np.empty((3, 3)), np.empty(3)
    for ch in range(m.shape[0]):
        for side in range(2):
            up, lo, ft, to = first + 4 * side, first + 4 * side + 1, first + 4 * side + 2, first + 4 * side + 3
            mf = m[ch, ft]
            toe = np.empty(3)
            for e in range(3):
                o = toe_offsets[side]
                toe[e] = mf[e, 0] * o[0] + mf[e, 1] * o[1] + mf[e, 2] * o[2]
            tg = targets[ch, side]
            t[0], t[1], t[2] = tg[0], max(tg[1], max(ankle_height, toe_height - toe[1]) + lift[ch, side]), tg[2]
            pa, pb, pc = pos[ch, up].copy(), pos[ch, lo].copy(), pos[ch, ft].copy()
            ab, bc = pb - pa, pc - pb
            l1 = math.sqrt(ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2])
            l2 = math.sqrt(bc[0] * bc[0] + bc[1] * bc[1] + bc[2] * bc[2])
            hint = m[ch, lo, :, 2].copy()
            b_new, c_new = _two_bone(pa, pc, l1, l2, t, ab, hint)
            pos[ch, lo] = b_new
            pos[ch, ft] = c_new
            pos[ch, to] = c_new + toe
            _swing(ab, b_new - pa, 1.0, rot)
            m[ch, up] = _matmul3(rot, m[ch, up])
            _swing(bc, c_new - b_new, 1.0, rot)
            m[ch, lo] = _matmul3(rot, m[ch, lo])


# ---------------------------------------------------------------------------------------------- layering


@njit(cache=True)
def _axes_quat(fx, fy, fz, ux, uy, uz, m, q):  # pragma: no cover
    _axes(fx, fy, fz, ux, uy, uz, m)
    quaternions(m.reshape(1, 3, 3), q.reshape(1, 4))


@njit(cache=True)
def blend_keys(a, b, t, out):  # pragma: no cover
    """``layering.blend_keys`` of key-joint samples (N, 12) from ``a`` to ``b`` by ``t`` (N,): positions and
    velocities lerp, the forward/up axes slerp (as quaternions of their Gram-Schmidt frames); t >= 1 gives ``b``,
    t <= 0 ``a``."""
    m, qa, qb = np.empty((3, 3)), np.empty(4), np.empty(4)
    for n in range(a.shape[0]):
        tn = t[n]
        if tn >= 1.0:
            out[n] = b[n]
            continue
        if tn <= 0.0:
            out[n] = a[n]
            continue
        for e in (0, 1, 2, 9, 10, 11):
            out[n, e] = a[n, e] + tn * (b[n, e] - a[n, e])
        _axes_quat(a[n, 3], a[n, 4], a[n, 5], a[n, 6], a[n, 7], a[n, 8], m, qa)
        _axes_quat(b[n, 3], b[n, 4], b[n, 5], b[n, 6], b[n, 7], b[n, 8], m, qb)
        d = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
        sign = 1.0
        if d < 0:
            sign, d = -1.0, -d
        theta = math.acos(min(max(d, -1.0), 1.0))
        s = math.sin(theta)
        if s < 1e-6:
            wa, wb = 1.0 - tn, tn
        else:
            wa, wb = math.sin((1.0 - tn) * theta) / s, math.sin(tn * theta) / s
        w = wa * qa[0] + wb * sign * qb[0]
        x = wa * qa[1] + wb * sign * qb[1]
        y = wa * qa[2] + wb * sign * qb[2]
        z = wa * qa[3] + wb * sign * qb[3]
        k = max(math.sqrt(w * w + x * x + y * y + z * z), 1e-12)
        w, x, y, z = w / k, x / k, y / k, z / k
        out[n, 3], out[n, 4], out[n, 5] = 2 * x * z + 2 * w * y, 2 * y * z - 2 * w * x, 1 - 2 * x * x - 2 * y * y
        out[n, 6], out[n, 7], out[n, 8] = 2 * x * y - 2 * w * z, 1 - 2 * x * x - 2 * z * z, 2 * y * z + 2 * w * x


# ---------------------------------------------------------------------------------------------- contacts


@njit(cache=True)
def _closest(p1, u, a, p2, v, e):  # pragma: no cover
    """``colliders._closest``: the distance between segments p1 + s u and p2 + t v (``a``, ``e``: |u|^2, |v|^2)."""
    rx, ry, rz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    f = v[0] * rx + v[1] * ry + v[2] * rz
    c = u[0] * rx + u[1] * ry + u[2] * rz
    b = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    eps = 1e-12
    sa, se = max(a, eps), max(e, eps)
    denom = a * e - b * b
    s = min(max((b * f - c * e) / max(denom, eps), 0.0), 1.0) if denom > eps else 0.0
    t = (b * s + f) / se
    if t < 0.0:
        s, t = min(max(-c / sa, 0.0), 1.0), 0.0
    elif t > 1.0:
        s, t = min(max((b - c) / sa, 0.0), 1.0), 1.0
    if e <= eps:
        s, t = min(max(-c / sa, 0.0), 1.0), 0.0
    if a <= eps:
        s, t = 0.0, min(max(f / se, 0.0), 1.0)
    dx = (p1[0] + s * u[0]) - (p2[0] + t * v[0])
    dy = (p1[1] + s * u[1]) - (p2[1] + t * v[1])
    dz = (p1[2] + s * u[2]) - (p2[2] + t * v[2])
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def deepest_overlap(sa, sb, radius_sums):  # pragma: no cover
    """``colliders.deepest_overlap``: the largest ``radius_sums[i, j]`` less the distance between segments ``sa[i]``
    and ``sb[j]`` ((N, 2, 3) and (M, 2, 3))."""
    best = -np.inf
    for i in range(sa.shape[0]):
        p1 = sa[i, 0]
        u = sa[i, 1] - p1
        a = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        for j in range(sb.shape[0]):
            p2 = sb[j, 0]
            v = sb[j, 1] - p2
            e = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
            d = radius_sums[i, j] - _closest(p1, u, a, p2, v, e)
            if d > best:
                best = d
    return best
