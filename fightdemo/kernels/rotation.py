"""Quaternion rotation (``quat.rotate``) and the rotation-matrix helpers the character update and the layering share:
world axes from forward and up vectors, the swing between two vectors, 3x3 products, matrices to quaternions.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numba import guvectorize, njit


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
def _unit(x, y, z):  # pragma: no cover
    n = math.sqrt(x * x + y * y + z * z)
    d = max(n, 1e-12)
    return x / d, y / d, z / d, n


@njit(cache=True)
def _axes_quat(fx, fy, fz, ux, uy, uz, m, q):  # pragma: no cover
    _axes(fx, fy, fz, ux, uy, uz, m)
    quaternions(m.reshape(1, 3, 3), q.reshape(1, 4))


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
