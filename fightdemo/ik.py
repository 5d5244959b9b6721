"""Vectorised kinematics helpers on global rotations: FK, swing corrections towards target positions, two-bone IK.

Every function keeps the bone lengths of ``offsets`` exact: positions are always rebuilt from rotations.
Arrays carry any leading batch shape (..., J, 4|3).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from fightdemo import quat

cross, rotate = quat.cross, quat.rotate


def _unit(v: np.ndarray, eps: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))  # np.linalg.norm's arithmetic, without its wrapper
    return v / np.maximum(n, eps), n[..., 0]


def swing_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest rotation (..., 4) taking direction a onto direction b; identity where either is zero-length."""
    a, na = _unit(a)
    b, nb = _unit(b)
    d = (a * b).sum(axis=-1)
    q = np.concatenate([(1.0 + d)[..., None], cross(a, b)], axis=-1)
    # opposite directions: half turn about any axis orthogonal to a
    other = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    axis, _ = _unit(cross(a, other))
    half = np.concatenate([np.zeros(d.shape + (1,)), axis], axis=-1)
    q = np.where((d < -1.0 + 1e-10)[..., None], half, q)
    q = np.where(((na < 1e-12) | (nb < 1e-12))[..., None], quat.identity(d.shape), q)
    return quat.normalize(q)


@lru_cache(maxsize=8)
def _structure(parents: tuple[int, ...]) -> tuple[list[np.ndarray], np.ndarray]:
    """Joints grouped by depth, and each joint's only child (-1 when it has none or several)."""
    depth = np.zeros(len(parents), int)
    for j, p in enumerate(parents):
        depth[j] = 0 if p < 0 else depth[p] + 1
    levels = [np.flatnonzero(depth == d) for d in range(depth.max() + 1)]
    only = np.full(len(parents), -1)
    for j in range(len(parents)):
        kids = [c for c, p in enumerate(parents) if p == j]
        if len(kids) == 1:
            only[j] = kids[0]
    return levels, only


def levels(parents: tuple[int, ...]) -> list[np.ndarray]:
    """Joint indices grouped by depth in the tree, root first."""
    return _structure(tuple(parents))[0]


def only_child(parents: tuple[int, ...]) -> np.ndarray:
    """Each joint's only child, -1 where it has none or several."""
    return _structure(tuple(parents))[1]


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


def fk_global(parents: tuple[int, ...], offsets: np.ndarray, grot: np.ndarray, root_pos: np.ndarray) -> np.ndarray:
    """Positions (..., J, 3) of joints with global rotations ``grot`` (..., J, 4), joint 0 at ``root_pos``."""
    levels, _ = _structure(tuple(parents))
    par = np.asarray(parents)
    m = quat.to_matrix(grot)
    pos = np.empty(grot.shape[:-1] + (3,))
    pos[..., 0, :] = root_pos
    for lev in levels[1:]:
        p = par[lev]
        pos[..., lev, :] = pos[..., p, :] + _apply(m[..., p, :, :], offsets[lev])
    return pos


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def two_bone(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray | None = None,
    hint: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic two-bone IK: new middle and end positions (b', c') of the chain a-b-c reaching for ``target``.

    Law of cosines; |b'-a| = |b-a| and |c'-b'| = |c-b| exactly. Unreachable targets straighten the chain
    towards them (or fold it when too close). The bend plane contains the pole direction (default: the
    middle joint's current offset b - a); where that is parallel to the target line, ``hint`` is used.
    """
    ab = b - a
    return two_bone_lengths(a, c, _norm(ab), _norm(c - b), target, ab if pole is None else pole, hint)


def two_bone_lengths(
    a: np.ndarray,
    c: np.ndarray,
    l1: np.ndarray,
    l2: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray,
    hint: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`two_bone` of the chain a-b-c given its bone lengths |b-a|, |c-b| and the pole (for a caller that has
    them)."""
    u = target - a
    d0 = _norm(u)
    u = u / np.maximum(d0, 1e-12)[..., None]
    if (d0 < 1e-9).any():
        u = np.where((d0 < 1e-9)[..., None], _unit(c - a)[0], u)
    d = np.minimum(np.maximum(d0, np.abs(l1 - l2)), l1 + l2)  # np.clip, without its wrapper

    def perp(v):
        return _unit(v - u * np.add.reduce(v * u, axis=-1, keepdims=True))

    v, nv = perp(pole)
    degenerate = nv < 1e-6
    if hint is not None and degenerate.any():  # the chain is straight along the target line: bend towards the hint
        vh, nh = perp(hint)
        v = np.where(degenerate[..., None], vh, v)
        nv = np.where(degenerate, nh, nv)
        degenerate = nv < 1e-6
    if degenerate.any():
        any_perp, _ = perp(np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])))
        v = np.where(degenerate[..., None], any_perp, v)
    cos_a = np.minimum(np.maximum((l1**2 + d**2 - l2**2) / np.maximum(2 * l1 * d, 1e-12), -1.0), 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    b_new = a + l1[..., None] * (cos_a[..., None] * u + sin_a[..., None] * v)
    c_new = a + d[..., None] * u
    return b_new, c_new


def two_bone_rotations(
    qa: np.ndarray,
    qb: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray | None = None,
    hint: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`two_bone`, also swinging the global rotations of a and b onto the new bones: (qa', qb', b', c')."""
    b_new, c_new = two_bone(a, b, c, target, pole, hint)
    qa_new = quat.normalize(quat.mul(swing_between(b - a, b_new - a), qa))
    qb_new = quat.normalize(quat.mul(swing_between(c - b, c_new - b_new), qb))
    return qa_new, qb_new, b_new, c_new


def _unit3(v: list[float], eps: float = 1e-12) -> tuple[list[float], float]:
    """:func:`_unit` of one 3-vector in plain floats: the unit vector and the length."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    d = max(n, eps)
    return [v[0] / d, v[1] / d, v[2] / d], n


def two_bone_floats(
    a: list[float],
    c: list[float],
    l1: float,
    l2: float,
    target: list[float],
    pole: list[float],
    hint: list[float] | None = None,
) -> tuple[list[float], list[float]]:
    """:func:`two_bone_lengths` of one chain in plain Python floats (a few chains per step: no numpy call overhead).

    The same IEEE arithmetic in the same order as the vectorised version, so the same results.
    """
    a0, a1, a2 = a
    u0, u1, u2 = target[0] - a0, target[1] - a1, target[2] - a2
    d0 = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if d0 < 1e-9:
        u0, u1, u2 = _unit3([c[0] - a0, c[1] - a1, c[2] - a2])[0]
    else:
        n = max(d0, 1e-12)
        u0, u1, u2 = u0 / n, u1 / n, u2 / n
    d = min(max(d0, abs(l1 - l2)), l1 + l2)
    p0, p1, p2 = pole
    p = p0 * u0 + p1 * u1 + p2 * u2  # the pole made orthogonal to the target line, then unit
    v0, v1, v2 = p0 - u0 * p, p1 - u1 * p, p2 - u2 * p
    nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if nv < 1e-6:  # the chain is straight along the target line: bend towards the hint, else any perpendicular
        (v0, v1, v2), nv = _perp3(hint, u0, u1, u2) if hint is not None else ((v0, v1, v2), nv)
        if nv < 1e-6:
            (v0, v1, v2), nv = _perp3([1.0, 0.0, 0.0] if abs(u0) < 0.9 else [0.0, 1.0, 0.0], u0, u1, u2)
    else:
        n = max(nv, 1e-12)
        v0, v1, v2 = v0 / n, v1 / n, v2 / n
    cos_a = min(max((l1 * l1 + d * d - l2 * l2) / max(2 * l1 * d, 1e-12), -1.0), 1.0)
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    b_new = [
        a0 + l1 * (cos_a * u0 + sin_a * v0),
        a1 + l1 * (cos_a * u1 + sin_a * v1),
        a2 + l1 * (cos_a * u2 + sin_a * v2),
    ]
    return b_new, [a0 + d * u0, a1 + d * u1, a2 + d * u2]


def _perp3(v: list[float], u0: float, u1: float, u2: float) -> tuple[list[float], float]:
    """``v`` made orthogonal to the unit vector u, then unit (:func:`_unit`): the direction and the length before."""
    p = v[0] * u0 + v[1] * u1 + v[2] * u2
    return _unit3([v[0] - u0 * p, v[1] - u1 * p, v[2] - u2 * p])
