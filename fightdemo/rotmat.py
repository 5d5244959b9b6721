"""Rotation matrices for the per-step hot path, where one matrix product replaces many quaternion operations.

Vectors are rows: ``v @ m.T`` rotates ``v`` by ``m`` (the same rotation as ``quat.rotate(q, v)`` for
``m = quat.to_matrix(q)``). Angles and axes follow :mod:`fightdemo.quat`: yaw 0 faces +Z, positive towards +X.
"""

from __future__ import annotations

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
    f = fwd / np.maximum(np.sqrt((fwd * fwd).sum(axis=-1, keepdims=True)), 1e-12)
    u = up - f * (up * f).sum(axis=-1, keepdims=True)
    u = u / np.maximum(np.sqrt((u * u).sum(axis=-1, keepdims=True)), 1e-12)
    m = np.empty(f.shape + (3,))
    m[..., 0], m[..., 1], m[..., 2] = cross(u, f), u, f
    return m


def swing(a: np.ndarray, b: np.ndarray, weight: float | np.ndarray = 1.0) -> np.ndarray:
    """Rotations (..., 3, 3) turning direction ``a`` ``weight`` of the way (by angle) onto ``b`` (Rodrigues).

    Identity where either is zero-length or they are parallel; opposite directions turn about an axis
    orthogonal to ``a``.
    """
    a = a / np.maximum(np.sqrt((a * a).sum(axis=-1, keepdims=True)), 1e-12)
    b = b / np.maximum(np.sqrt((b * b).sum(axis=-1, keepdims=True)), 1e-12)
    axis = cross(a, b)
    s = np.sqrt((axis * axis).sum(axis=-1))
    c = (a * b).sum(axis=-1)
    opposite = (s < 1e-9) & (c < 0)
    if opposite.any():
        other = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        alt = cross(a, other)
        axis = np.where(opposite[..., None], alt, axis)
        s = np.where(opposite, np.sqrt((alt * alt).sum(axis=-1)), s)
    k = axis / np.maximum(s, 1e-300)[..., None]
    theta = np.arctan2(np.where(opposite, 0.0, s), c) * weight
    sin, one_cos = np.sin(theta)[..., None, None], (1.0 - np.cos(theta))[..., None, None]
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    skew = np.zeros(k.shape[:-1] + (3, 3))
    skew[..., 0, 1], skew[..., 0, 2], skew[..., 1, 2] = -kz, ky, -kx
    skew[..., 1, 0], skew[..., 2, 0], skew[..., 2, 1] = kz, -ky, kx
    return np.eye(3) + sin * skew + one_cos * (skew @ skew)
