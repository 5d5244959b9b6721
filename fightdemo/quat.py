"""Vectorised quaternion math on numpy arrays, (..., 4) in (w, x, y, z) order.

Rotations act on column vectors: ``rotate(q, v)`` is ``R(q) @ v``; ``mul(a, b)``
applies ``b`` first, then ``a``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from fightdemo import kernels

_F64 = np.dtype(np.float64)
_AXES = {"X": 0, "Y": 1, "Z": 2}


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), eps)


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def inv(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion (its conjugate)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross's axis handling costs more than the product on small arrays).

    The components are rotated by slicing a doubled copy: (a1, a2, a0) is ``aa[1:4]``, cheaper than fancy indexing.
    """
    aa, bb = np.concatenate((a, a), axis=-1), np.concatenate((b, b), axis=-1)
    return aa[..., 1:4] * bb[..., 2:5] - aa[..., 2:5] * bb[..., 1:4]


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q) @ v`` over the leading axes (broadcast); float64 in one compiled pass
    (:func:`fightdemo.kernels.rotation.rotate`, the same arithmetic without numpy's temporaries: 60x faster on the
    clip database's series at start-up)."""
    if getattr(q, "dtype", None) == _F64 and getattr(v, "dtype", None) == _F64:
        return kernels.rotation.rotate(q, v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)[..., None]
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    return np.concatenate([np.cos(angle / 2), axis * np.sin(angle / 2)], axis=-1)


def from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles as BVH writes them: channel order ``order`` (e.g. "ZXY").

    The rotation is R = R_order[0] @ R_order[1] @ R_order[2], angles in degrees.
    """
    angles = np.radians(np.asarray(angles_deg, dtype=float))
    q = identity(angles.shape[:-1])
    for k, axis_name in enumerate(order):
        axis = np.zeros(3)
        axis[_AXES[axis_name]] = 1.0
        q = mul(q, from_axis_angle(axis, angles[..., k]))
    return q


def to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Inverse of :func:`from_euler` (degrees), for any of the six Tait-Bryan orders."""
    m = to_matrix(q)
    i, j, k = (_AXES[c] for c in order)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    # R = Ri(a) Rj(b) Rk(c): m[i,k] = sign*sin(b)
    b = np.arcsin(np.clip(sign * m[..., i, k], -1.0, 1.0))
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    return np.degrees(np.stack([a, b, c], axis=-1))


def _quadratic_map() -> tuple[np.ndarray, np.ndarray]:
    """R(q) entries as one linear map of the products q_i q_j (16 -> 9), plus the identity's constant."""
    a = np.zeros((4, 4, 3, 3))
    w, x, y, z = range(4)
    for i, j, r, c, k in (
        (y, y, 0, 0, -2),
        (z, z, 0, 0, -2),
        (x, y, 0, 1, 2),
        (w, z, 0, 1, -2),
        (x, z, 0, 2, 2),
        (w, y, 0, 2, 2),
        (x, y, 1, 0, 2),
        (w, z, 1, 0, 2),
        (x, x, 1, 1, -2),
        (z, z, 1, 1, -2),
        (y, z, 1, 2, 2),
        (w, x, 1, 2, -2),
        (x, z, 2, 0, 2),
        (w, y, 2, 0, -2),
        (y, z, 2, 1, 2),
        (w, x, 2, 1, 2),
        (x, x, 2, 2, -2),
        (y, y, 2, 2, -2),
    ):
        a[i, j, r, c] += k
    return a.reshape(16, 9), np.eye(3).reshape(9)


def _shepperd_map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shepperd's four candidate (unnormalised) quaternions and the diagonal that picks one, as linear maps of R's 9
    entries."""
    c = np.zeros((3, 3, 4, 4))
    const = np.zeros((4, 4))
    # candidate rows: 4 * {w, x, y, z} * {w, x, y, z}[row]; trace terms written out per entry
    rows = (
        (
            (None, [(0, 0, 1), (1, 1, 1), (2, 2, 1)], 1.0),
            ([(2, 1, 1), (1, 2, -1)], None, 0.0),
            ([(0, 2, 1), (2, 0, -1)], None, 0.0),
            ([(1, 0, 1), (0, 1, -1)], None, 0.0),
        ),
        (
            ([(2, 1, 1), (1, 2, -1)], None, 0.0),
            (None, [(0, 0, 1), (1, 1, -1), (2, 2, -1)], 1.0),
            ([(0, 1, 1), (1, 0, 1)], None, 0.0),
            ([(0, 2, 1), (2, 0, 1)], None, 0.0),
        ),
        (
            ([(0, 2, 1), (2, 0, -1)], None, 0.0),
            ([(0, 1, 1), (1, 0, 1)], None, 0.0),
            (None, [(0, 0, -1), (1, 1, 1), (2, 2, -1)], 1.0),
            ([(1, 2, 1), (2, 1, 1)], None, 0.0),
        ),
        (
            ([(1, 0, 1), (0, 1, -1)], None, 0.0),
            ([(0, 2, 1), (2, 0, 1)], None, 0.0),
            ([(1, 2, 1), (2, 1, 1)], None, 0.0),
            (None, [(0, 0, -1), (1, 1, -1), (2, 2, 1)], 1.0),
        ),
    )
    for r, row in enumerate(rows):
        for k, (off, diag, k0) in enumerate(row):
            for i, j, v in (off or []) + (diag or []):
                c[i, j, r, k] += v
            const[r, k] = k0
    d = np.zeros((3, 3, 4))
    d[0, 0, 0] = d[1, 1, 0] = d[2, 2, 0] = 1.0
    d[0, 0, 1] = d[1, 1, 2] = d[2, 2, 3] = 1.0
    return c.reshape(9, 16), const.reshape(16), d.reshape(9, 4)


_TO_MATRIX, _EYE9 = _quadratic_map()
_CANDS, _CANDS0, _DIAG = _shepperd_map()


def to_matrix(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    outer = (q[..., :, None] * q[..., None, :]).reshape(q.shape[:-1] + (16,))
    return (outer @ _TO_MATRIX + _EYE9).reshape(q.shape[:-1] + (3, 3))


@lru_cache(maxsize=16)
def _fours(n: int) -> np.ndarray:
    """0, 4, 8, .. (n of them): the first candidate row of each matrix in :func:`from_matrix` (read-only, cached)."""
    a = np.arange(n) * 4
    a.flags.writeable = False
    return a


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrix to unit quaternion (Shepperd's method, vectorised: the candidates are linear in the entries)."""
    m = np.asarray(m, dtype=float)
    flat = m.reshape(-1, 9)
    cands = (flat @ _CANDS + _CANDS0).reshape(-1, 4)  # 4 candidates per matrix
    q = cands[_fours(len(flat)) + (flat @ _DIAG).argmax(axis=-1)]
    q *= np.copysign(1.0 / np.maximum(np.sqrt(np.add.reduce(q * q, axis=-1)), 1e-12), q[:, 0])[:, None]
    return q.reshape(m.shape[:-2] + (4,))


def from_frame(
    primary: np.ndarray, secondary: np.ndarray, rest_primary: np.ndarray, rest_secondary: np.ndarray
) -> np.ndarray:
    """Rotation taking the rest frame (rest_primary, rest_secondary) onto (primary, secondary).

    The primary axis is matched exactly; the secondary is made orthogonal to it first.
    """

    def basis(p, s):
        p = p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-12)
        s = s - p * np.sum(s * p, axis=-1, keepdims=True)
        s = s / np.maximum(np.linalg.norm(s, axis=-1, keepdims=True), 1e-12)
        return np.stack([p, s, np.cross(p, s)], axis=-1)

    posed = basis(primary, secondary)
    rest = basis(np.broadcast_to(rest_primary, np.shape(primary)), np.broadcast_to(rest_secondary, np.shape(primary)))
    return from_matrix(posed @ np.swapaxes(rest, -1, -2))


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Shortest-path spherical interpolation, t broadcast against a[..., 0]."""
    t = np.asarray(t, dtype=float)[..., None] if np.ndim(t) else np.asarray(t, dtype=float)
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    safe = np.where(small, 1.0, sin)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(small, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def average(q: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Weighted mean rotation of q (N, 4): sign-aligned sum, renormalised (rotations close together)."""
    ref = q[np.argmax(weights)] if weights is not None else q[0]
    aligned = np.where((q @ ref)[:, None] < 0, -q, q)
    w = np.ones(len(q)) if weights is None else weights
    return normalize(np.sum(aligned * w[:, None], axis=0))


def unroll(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along a time axis so consecutive quaternions lie in the same hemisphere."""
    q = np.moveaxis(q.copy(), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (radians) of the rotated +Z axis in the XZ plane, 0 along +Z, positive towards +X."""
    f = rotate(q, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(f[..., 0], f[..., 2])


def from_yaw(angle: np.ndarray) -> np.ndarray:
    return from_axis_angle(np.array([0.0, 1.0, 0.0]), angle)
