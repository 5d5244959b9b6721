"""The control interface's stage: two key-joint series blended (positions and velocities linearly, the axes by a
quaternion slerp).

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fightdemo.kernels.rotation import _axes_quat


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
