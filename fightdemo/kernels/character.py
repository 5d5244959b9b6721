"""The character update's stage: forward kinematics from the generator's pose, the legs' two-bone IK onto the foot
locks.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fightdemo.kernels.rotation import _axes, _matmul3, _swing, _unit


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


@njit(cache=True)
def _bigger(a, b):  # pragma: no cover
    """Python's ``max(a, b)``: ``b`` only where it is larger (ties and NaN keep ``a``)."""
    return b if b > a else a


@njit(cache=True)
def feet_step(
    m,
    free,
    velocity,
    contact,
    shown,
    target,
    weight,
    locked,
    rotation,
    foot,
    enabled,
    drift,
    release_step,
    dt,
    clearance,
    swing_speed,
    new_target,
    new_weight,
    new_locked,
    new_rotation,
    goals,
    lifts,
):  # pragma: no cover
    """``character._feet_step`` of every character's two feet: the foot locks (``target`` (B, 2, 3), ``weight``,
    ``locked`` (B, 2), ``rotation`` (B, 2, 3, 3)) advanced one frame into the ``new_`` arrays, the IK ``goals``
    (B, 2, 3) and swing ``lifts`` (B, 2). ``free``, ``velocity`` (B, 2, 3): the feet before IK and their predicted
    velocities; ``contact`` (B, 2) the predicted contacts; ``shown`` (B, 2, 3) the feet as last shown; ``foot`` the
    two foot joints. A held foot's rotation in ``m`` (B, 21, 3, 3) becomes the one captured at its lock's onset,
    blended with the prediction by the hold's weight while any hold of the batch fades in or out."""
    fading = False
    for k in range(m.shape[0]):
        for j in range(2):
            f0, f1, f2 = free[k, j, 0], free[k, j, 1], free[k, j, 2]
            t0, t1, t2 = target[k, j, 0], target[k, j, 1], target[k, j, 2]
            w_old, held, touching = weight[k, j], locked[k, j], contact[k, j]
            if not enabled:
                w, now = 0.0, False
            else:
                onset = touching and not held and w_old <= 0.0
                if onset:
                    t0, t1, t2 = f0 + w_old * (t0 - f0), f1 + w_old * (t1 - f1), f2 + w_old * (t2 - f2)
                dx, dy, dz = f0 - t0, f1 - t1, f2 - t2
                now = (held or onset) and touching and not math.sqrt(dx * dx + dy * dy + dz * dz) > drift
                w = 1.0 if now else _bigger(0.0, w_old - release_step)
            new_target[k, j, 0], new_target[k, j, 1], new_target[k, j, 2] = t0, t1, t2
            new_weight[k, j], new_locked[k, j] = w, now
            g0, g1, g2 = f0 + w * (t0 - f0), f1 + w * (t1 - f1), f2 + w * (t2 - f2)
            goals[k, j, 0], goals[k, j, 1], goals[k, j, 2] = g0, g1, g2
            if now and not held:  # a new hold: capture the foot's rotation
                new_rotation[k, j] = m[k, foot[j]]
            else:
                new_rotation[k, j] = rotation[k, j]
            if w > 0.0 and w != 1.0:
                fading = True
            vx = _bigger(abs(velocity[k, j, 0]), abs((g0 - shown[k, j, 0]) / dt))
            vz = _bigger(abs(velocity[k, j, 2]), abs((g2 - shown[k, j, 2]) / dt))
            s = math.sqrt(vx * vx + vz * vz) / swing_speed
            s = 0.0 if 0.0 > s else s
            lifts[k, j] = clearance * (1.0 if 1.0 < s else s) * (1.0 - w)
    up, fwd = np.empty(3), np.empty(3)
    for k in range(m.shape[0]):
        for j in range(2):
            w = new_weight[k, j]
            if not w > 0.0:
                continue
            r, mf = new_rotation[k, j], m[k, foot[j]]
            if not fading:  # no hold fading in or out: held or free as they are
                mf[:] = r
            else:  # every held foot's up and forward axes blended with the prediction
                v = 1.0 - w
                for i in range(3):
                    up[i] = w * r[i, 1] + v * mf[i, 1]
                    fwd[i] = w * r[i, 2] + v * mf[i, 2]
                _axes(fwd[0], fwd[1], fwd[2], up[0], up[1], up[2], mf)
