"""The control interface's stage: every fighter's layers mixed in one call (:func:`mix_many`), and two key-joint series
blended (positions and velocities linearly, the axes by a quaternion slerp).

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares
``blend_keys`` with the numpy code it replaced, tests/test_layering.py ``mix_many`` with ``layering.mix``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fightdemo.kernels.rotation import _axes_quat


@njit(cache=True)
def _blend_row(a, b, tn, out, m, qa, qb):  # pragma: no cover
    """One key-joint sample (12,) of :func:`blend_keys` into ``out`` (``m`` (3, 3), ``qa``, ``qb`` (4,): scratch)."""
    if tn >= 1.0:
        out[:] = b
        return
    if tn <= 0.0:
        out[:] = a
        return
    for e in (0, 1, 2, 9, 10, 11):
        out[e] = a[e] + tn * (b[e] - a[e])
    _axes_quat(a[3], a[4], a[5], a[6], a[7], a[8], m, qa)
    _axes_quat(b[3], b[4], b[5], b[6], b[7], b[8], m, qb)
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
    out[3], out[4], out[5] = 2 * x * z + 2 * w * y, 2 * y * z - 2 * w * x, 1 - 2 * x * x - 2 * y * y
    out[6], out[7], out[8] = 2 * x * y - 2 * w * z, 1 - 2 * x * x - 2 * z * z, 2 * y * z + 2 * w * x


@njit(cache=True)
def blend_keys(a, b, t, out):  # pragma: no cover
    """``layering.blend_keys`` of key-joint samples (N, 12) from ``a`` to ``b`` by ``t`` (N,): positions and
    velocities lerp, the forward/up axes slerp (as quaternions of their Gram-Schmidt frames); t >= 1 gives ``b``,
    t <= 0 ``a``."""
    m, qa, qb = np.empty((3, 3)), np.empty(4), np.empty(4)
    for n in range(a.shape[0]):
        _blend_row(a[n], b[n], t[n], out[n], m, qa, qb)


@njit(cache=True)
def _np_mod(x, y):  # pragma: no cover
    """numpy's float ``np.mod``: fmod, moved onto the divisor's sign."""
    m = np.fmod(x, y)
    if m != 0.0:
        if (y < 0.0) != (m < 0.0):
            m += y
    else:
        m = math.copysign(0.0, y)
    return m


@njit(cache=True)
def _blend_root(acc, b, t, dx, dz, ang_a, ang_b):  # pragma: no cover
    """``layering.blend_root`` of root samples (7, 8) by a weight 0 < t < 1, in place of ``acc``: every field lerps,
    the direction (columns dx, dz) by its angle; ``ang_a``, ``ang_b`` (7,) are the two directions' angles, taken by
    numpy's arctan2 (libm's atan2 may round 1 ulp away from it)."""
    for s in range(acc.shape[0]):
        for e in range(acc.shape[1]):
            acc[s, e] = acc[s, e] + t * (b[s, e] - acc[s, e])
        ang = ang_a[s] + t * (_np_mod(ang_b[s] - ang_a[s] + np.pi, 2 * np.pi) - np.pi)
        acc[s, dx], acc[s, dz] = math.sin(ang), math.cos(ang)


@njit(cache=True)
def mix_many(
    roots,
    keys,
    counts,
    full,
    weights,
    pri,
    layer_weights,
    gains,
    offsets,
    angles,
    pos_x,
    pos_z,
    dx,
    dz,
    out_root,
    out_keys,
    redo,
):  # pragma: no cover
    """``layering.mix`` of every fighter's override layers (no base series, no additive-mode layer): fighter f's
    ``counts[f]`` layers, in list order, with series ``roots[f, l]`` (7, 8) and ``keys[f, l]`` (7, 11, 12), blend
    weights ``weights[f, l]`` (clamped to 0..1; ``full[f]``: all of them 1), priorities ``pri[f, l]`` (12, -inf where
    not owned), then the additive offsets ``offsets[f, l]`` (3,) scaled by ``layer_weights[f, l] * gains[f, l]``
    (12,). Root columns ``pos_x``, ``pos_z`` take the offset's x, z; ``dx``, ``dz`` are the direction's, and
    ``angles[f, l]`` (7,) its angle (numpy's arctan2); into ``out_root`` (F, 7, 8) and ``out_keys`` (F, 7, 11, 12).
    A root ramped over a root that was itself blended needs its accumulated direction's angle, which only the caller's
    numpy gives: ``redo[f]`` is set, and the caller mixes that fighter itself."""
    nf, nch = roots.shape[0], pri.shape[2]
    nk = nch - 1
    order = np.empty((roots.shape[1], nch), np.int64)
    acc_keys = np.empty((nk, keys.shape[2], 12))
    have = np.empty(nch, np.bool_)
    w = np.empty(nch)
    m, qa, qb, row = np.empty((3, 3)), np.empty(4), np.empty(4), np.empty(12)
    for f in range(nf):
        n = counts[f]
        if full[f]:  # nothing ramping: each channel from its top owner (ties: the later layer)
            for c in range(nch):
                top = 0
                for l in range(n):
                    if pri[f, l, c] >= pri[f, top, c]:
                        top = l
                if c == 0:
                    out_root[f] = roots[f, top]
                else:
                    out_keys[f, :, c - 1] = keys[f, top, :, c - 1]
        else:  # owners stacked by ascending priority per channel (a stable sort), each blended over the ones below
            for c in range(nch):
                for r in range(n):
                    l = r
                    while l > 0 and pri[f, order[l - 1, c], c] > pri[f, r, c]:
                        order[l, c] = order[l - 1, c]
                        l -= 1
                    order[l, c] = r
            acc_root = out_root[f]
            acc_root[:] = roots[f, order[0, 0]]
            source = order[0, 0]  # the layer the root is a copy of (-1: a blend)
            for c in range(nk):
                acc_keys[c] = keys[f, order[0, c + 1], :, c]
            have[:] = False
            for r in range(n):
                for c in range(nch):
                    owned = math.isfinite(pri[f, order[r, c], c])
                    w[c] = (weights[f, order[r, c]] if have[c] else 1.0) if owned else 0.0
                    have[c] = have[c] or owned
                if w[0] >= 1.0:
                    acc_root[:] = roots[f, order[r, 0]]
                    source = order[r, 0]
                elif w[0] > 0.0:
                    if source < 0:
                        redo[f] = True
                    else:
                        _blend_root(
                            acc_root, roots[f, order[r, 0]], w[0], dx, dz, angles[f, source], angles[f, order[r, 0]]
                        )
                    source = -1
                for c in range(nk):
                    wk = w[c + 1]
                    if wk >= 1.0:
                        acc_keys[c] = keys[f, order[r, c + 1], :, c]
                    elif wk > 0.0:
                        src = keys[f, order[r, c + 1]]
                        for s in range(acc_keys.shape[1]):
                            row[:] = acc_keys[c, s]
                            _blend_row(row, src[s, c], wk, acc_keys[c, s], m, qa, qb)
            for c in range(nk):
                out_keys[f, :, c] = acc_keys[c]
        for l in range(n):  # the additive offsets, layer by layer
            off = offsets[f, l]
            if off[0] == 0.0 and off[1] == 0.0 and off[2] == 0.0:
                continue
            g0 = layer_weights[f, l] * gains[f, l, 0]
            any_g = g0 != 0.0
            for c in range(1, nch):
                any_g = any_g or layer_weights[f, l] * gains[f, l, c] != 0.0
            if not any_g:
                continue
            for s in range(out_root.shape[1]):
                out_root[f, s, pos_x] += g0 * off[0]
                out_root[f, s, pos_z] += g0 * off[2]
            for c in range(nk):
                g = layer_weights[f, l] * gains[f, l, c + 1]
                for s in range(out_keys.shape[1]):
                    for e in range(3):
                        out_keys[f, s, c, e] += g * off[e]
