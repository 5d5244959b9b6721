"""The collision stage: the deepest overlap between two fighters' capsules (segment-segment distances).

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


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
