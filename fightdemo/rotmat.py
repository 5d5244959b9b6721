"""Rotation matrices for the per-step hot path, where one matrix product replaces many quaternion operations.

Vectors are rows: ``v @ m.T`` rotates ``v`` by ``m`` (the same rotation as ``quat.rotate(q, v)`` for
``m = quat.to_matrix(q)``). Angles and axes follow :mod:`fightdemo.quat`: yaw 0 faces +Z, positive towards +X.
"""

from __future__ import annotations

import math

import numpy as np

from fightdemo.quat import cross


def yaw_matrices(yaw: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) about +Y by the angles ``yaw`` (...,) in radians: +Z goes to (sin yaw, 0, cos yaw)."""
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.zeros(yaw.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 2], m[..., 1, 1], m[..., 2, 0], m[..., 2, 2] = c, s, 1.0, -s, c
    return m


def axes_matrix(fwd: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) taking +Z onto ``fwd`` and +Y onto ``up`` (made orthogonal to fwd first, Gram-Schmidt)."""
    f = fwd / np.maximum(np.sqrt(_dot(fwd, fwd)), 1e-12)
    u = up - f * _dot(up, f)
    u = u / np.maximum(np.sqrt(_dot(u, u)), 1e-12)
    m = np.empty(f.shape + (3,))
    m[..., 0], m[..., 1], m[..., 2] = cross(u, f), u, f
    return m


def axes_matrix_floats(fwd: list[float], up: list[float]) -> list[list[float]]:
    """:func:`axes_matrix` of one frame in plain floats (the same arithmetic in the same order): the rows of the 3x3
    matrix."""
    n = max(math.sqrt(fwd[0] * fwd[0] + fwd[1] * fwd[1] + fwd[2] * fwd[2]), 1e-12)
    f0, f1, f2 = fwd[0] / n, fwd[1] / n, fwd[2] / n
    d = up[0] * f0 + up[1] * f1 + up[2] * f2
    u0, u1, u2 = up[0] - f0 * d, up[1] - f1 * d, up[2] - f2 * d
    n = max(math.sqrt(u0 * u0 + u1 * u1 + u2 * u2), 1e-12)
    u0, u1, u2 = u0 / n, u1 / n, u2 / n
    return [[u1 * f2 - u2 * f1, u0, f0], [u2 * f0 - u0 * f2, u1, f1], [u0 * f1 - u1 * f0, u2, f2]]


def swing(a: np.ndarray, b: np.ndarray, weight: float | np.ndarray = 1.0) -> np.ndarray:
    """Rotations (..., 3, 3) turning direction ``a`` ``weight`` of the way (by angle) onto ``b`` (Rodrigues).

    Identity where either is zero-length or they are parallel; opposite directions turn about an axis
    orthogonal to ``a``.
    """
    a = a / np.maximum(np.sqrt(_dot(a, a)), 1e-12)
    b = b / np.maximum(np.sqrt(_dot(b, b)), 1e-12)
    return _swing_unit(a, b, cross(a, b), weight)


def swing_pairs(ab: np.ndarray, weight: float | np.ndarray = 1.0) -> np.ndarray:
    """:func:`swing` from ``ab[..., 0, :]`` onto ``ab[..., 1, :]`` (..., 2, 3): the same rotations, with fewer numpy
    calls.

    Both directions are normalised at once and doubled at once for the cross product (:func:`fightdemo.quat.cross`).
    """
    ab = ab / np.maximum(np.sqrt(_dot(ab, ab)), 1e-12)
    d = np.concatenate((ab, ab), axis=-1)
    return _swing_unit(
        ab[..., 0, :], ab[..., 1, :], d[..., 0, 1:4] * d[..., 1, 2:5] - d[..., 0, 2:5] * d[..., 1, 1:4], weight
    )


def _swing_unit(a: np.ndarray, b: np.ndarray, axis: np.ndarray, weight: float | np.ndarray) -> np.ndarray:
    """:func:`swing` of unit directions ``a`` and ``b`` given their cross product ``axis``."""
    s = np.sqrt(np.add.reduce(axis * axis, axis=-1))
    c = np.add.reduce(a * b, axis=-1)
    parallel = s < 1e-9
    opposite = parallel & (c < 0) if parallel.any() else None
    if opposite is not None and opposite.any():
        other = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        alt = cross(a, other)
        axis = np.where(opposite[..., None], alt, axis)
        s = np.where(opposite, np.sqrt((alt * alt).sum(axis=-1)), s)
        theta = np.arctan2(np.where(opposite, 0.0, s), c) * weight
    else:
        theta = np.arctan2(s, c) * weight
    return _rodrigues(axis / np.maximum(s, 1e-300)[..., None], theta)


_SKEW_INDEX = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SKEW_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_EYE3 = np.eye(3)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis, kept (..., 1) for broadcasting (a ufunc reduce: no ndarray.sum wrapper)."""
    return np.add.reduce(a * b, axis=-1, keepdims=True)


def swing_floats(a: list[list[float]], b: list[list[float]], weight: float = 1.0) -> np.ndarray:
    """:func:`swing` of a few direction pairs given as lists of 3 floats: the (N, 3, 3) rotations, equal to
    :func:`swing`'s.

    Everything but the angle (np.arctan2: math.atan2 differs in last bits) and the product of the skew matrices
    (a BLAS product) runs in plain floats, the same IEEE arithmetic in the same order (math.sin and math.cos
    agree with numpy's). Opposite directions go to :func:`swing`.
    """
    skews, sines, cosines = [], [], []
    for p, q in zip(a, b, strict=True):
        n = max(math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]), 1e-12)
        p0, p1, p2 = p[0] / n, p[1] / n, p[2] / n
        n = max(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), 1e-12)
        q0, q1, q2 = q[0] / n, q[1] / n, q[2] / n
        x, y, z = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0
        s, c = math.sqrt(x * x + y * y + z * z), p0 * q0 + p1 * q1 + p2 * q2
        if s < 1e-9 and c < 0:
            return swing(np.array(a), np.array(b), weight)
        k = max(s, 1e-300)
        x, y, z = x / k, y / k, z / k
        skews += (
            x * 0.0,
            z * -1.0,
            y * 1.0,
            z * 1.0,
            x * 0.0,
            x * -1.0,
            y * -1.0,
            x * 1.0,
            x * 0.0,
        )  # as _SKEW_INDEX * _SKEW_SIGN
        sines.append(s)
        cosines.append(c)
    theta = (np.arctan2(sines, cosines) * weight).tolist()
    first, one_cos = [], []  # I + sin(theta) K, elementwise, and 1 - cos(theta)
    for i, t in enumerate(theta):
        sn, k = math.sin(t), skews[9 * i : 9 * i + 9]
        first += (
            1.0 + sn * k[0],
            0.0 + sn * k[1],
            0.0 + sn * k[2],
            0.0 + sn * k[3],
            1.0 + sn * k[4],
            0.0 + sn * k[5],
            0.0 + sn * k[6],
            0.0 + sn * k[7],
            1.0 + sn * k[8],
        )
        one_cos.append(1.0 - math.cos(t))
    n = len(theta)
    sk = np.array(skews).reshape(n, 3, 3)
    return np.array(first).reshape(n, 3, 3) + np.array(one_cos).reshape(n, 1, 1) * (sk @ sk)


def _rodrigues(k: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) by ``theta`` (...,) about the unit axes ``k`` (..., 3)."""
    sin, one_cos = np.sin(theta)[..., None, None], (1.0 - np.cos(theta))[..., None, None]
    skew = k[..., _SKEW_INDEX] * _SKEW_SIGN  # [[0, -kz, ky], [kz, 0, -kx], [-ky, kx, 0]]
    return _EYE3 + sin * skew + one_cos * (skew @ skew)
