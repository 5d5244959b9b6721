"""Capsule colliders on the canonical skeleton and one vectorised segment-segment distance over all pairs.

16 capsules per fighter: 3 torso (hips-spine, spine-chest, chest-neck), head, and per side upper arm,
forearm, hand, thigh, shin, foot. A capsule is a segment between two joints (or a joint and its end
site) and a radius; radii are typical half-widths of a 1.75 m adult's body parts.
"""

from __future__ import annotations

import math

import numpy as np

from fightdemo import kernels
from fightdemo.skeleton import CANONICAL, END_OFFSETS

REGIONS = ("head", "torso", "arms", "legs")
_J = CANONICAL.index
# (name, joint a, joint b or end site, radius in metres, region)
CAPSULES = (
    ("hips", "Hips", "Spine", 0.15, "torso"),
    ("belly", "Spine", "Chest", 0.14, "torso"),
    ("chest", "Chest", "Neck", 0.15, "torso"),
    ("head", "Head", "Head>", 0.10, "head"),
    ("upperarm_l", "UpperArm_L", "LowerArm_L", 0.055, "arms"),
    ("forearm_l", "LowerArm_L", "Hand_L", 0.045, "arms"),
    ("hand_l", "Hand_L", "Hand_L>", 0.05, "arms"),
    ("upperarm_r", "UpperArm_R", "LowerArm_R", 0.055, "arms"),
    ("forearm_r", "LowerArm_R", "Hand_R", 0.045, "arms"),
    ("hand_r", "Hand_R", "Hand_R>", 0.05, "arms"),
    ("thigh_l", "UpperLeg_L", "LowerLeg_L", 0.08, "legs"),
    ("shin_l", "LowerLeg_L", "Foot_L", 0.06, "legs"),
    ("foot_l", "Foot_L", "Toes_L>", 0.05, "legs"),
    ("thigh_r", "UpperLeg_R", "LowerLeg_R", 0.08, "legs"),
    ("shin_r", "LowerLeg_R", "Foot_R", 0.06, "legs"),
    ("foot_r", "Foot_R", "Toes_R>", 0.05, "legs"),
)
NAMES = tuple(c[0] for c in CAPSULES)
RADII = np.array([c[3] for c in CAPSULES])
REGION = np.array([REGIONS.index(c[4]) for c in CAPSULES])
TORSO = np.flatnonzero(REGION == REGIONS.index("torso"))
_A = np.array([_J(c[1]) for c in CAPSULES])
_B_JOINT = np.array([_J(c[2].rstrip(">")) for c in CAPSULES])
_B_END = np.array([c[2].endswith(">") for c in CAPSULES])
_END = np.array([END_OFFSETS[c[2].rstrip(">")] if c[2].endswith(">") else np.zeros(3) for c in CAPSULES])
_AB = np.stack([_A, _B_JOINT], axis=1)  # (16, 2) the joints at each capsule's ends
_ENDS = np.flatnonzero(_B_END)  # the capsules that end at an end site (head top, hands, toes), past their joint by
_ENDS_JOINT, _ENDS_OFFSET = _B_JOINT[_ENDS], _END[_ENDS].tolist()  # its offset in the joint's frame
# the capsules a strike connects with: forearm + hand for a punch, shin + foot for a kick
STRIKING = {
    "Hand_L": ("forearm_l", "hand_l"),
    "Hand_R": ("forearm_r", "hand_r"),
    "Foot_L": ("shin_l", "foot_l"),
    "Foot_R": ("shin_r", "foot_r"),
}
STRIKING["all"] = sum(STRIKING.values(), ())
STRIKING_INDEX = {k: np.array([NAMES.index(n) for n in v]) for k, v in STRIKING.items()}


def capsules(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Segment end points (16, 2, 3) of a pose's capsules from global rotations (21, 4) and positions (21, 3)."""
    out = positions.take(_AB, axis=0)  # take: the same rows as positions[_AB], without fancy indexing's overhead
    out[_ENDS, 1] += [
        _rotate(q, v) for q, v in zip(rotations.take(_ENDS_JOINT, axis=0).tolist(), _ENDS_OFFSET, strict=True)
    ]
    return out


def capsules_many(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """:func:`capsules` of every fighter at once (F, 16, 2, 3), from rotations (F, 21, 4) and positions (F, 21, 3): one
    gather and one compiled rotation (``kernels.rotation.rotate``, the arithmetic of :func:`_rotate`) for all."""
    out = positions.take(_AB, axis=1)
    out[:, _ENDS, 1] += kernels.rotation.rotate(rotations.take(_ENDS_JOINT, axis=1), _ENDS_OFFSET_ARRAY)
    return out


_ENDS_OFFSET_ARRAY = np.array(_ENDS_OFFSET)


def _rotate(q: list[float], v: list[float]) -> list[float]:
    """``quat.rotate`` of one vector by one quaternion (w, x, y, z): the same arithmetic on Python floats (five of them
    cost less than one numpy call each)."""
    w, ux, uy, uz = q
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (uy * vz - uz * vy), 2.0 * (uz * vx - ux * vz), 2.0 * (ux * vy - uy * vx)
    return [vx + w * tx + (uy * tz - uz * ty), vy + w * ty + (uz * tx - ux * tz), vz + w * tz + (ux * ty - uy * tx)]


def _clip01(x: np.ndarray) -> np.ndarray:
    """``np.clip(x, 0, 1)`` without its wrapper's overhead (the same values; a zero may keep its sign)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)


def segment_distances(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Closest distances (..., N, M) between segments ``s`` (..., N, 2, 3) and ``t`` (..., M, 2, 3), all pairs at
    once (leading axes broadcast: the pair search scores many escapes in one call).

    Ericson, Real-Time Collision Detection 5.1.9, with degenerate (point) segments handled by clamping.
    """
    p1, q1 = s[..., :, None, 0, :], s[..., :, None, 1, :]
    p2, q2 = t[..., None, :, 0, :], t[..., None, :, 1, :]
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    eps = 1e-12
    sa, se = np.maximum(a, eps), np.maximum(e, eps)
    denom = a * e - b * b
    sn = np.where(denom > eps, _clip01((b * f - c * e) / np.maximum(denom, eps)), 0.0)
    tn = (b * sn + f) / se
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    sn = np.where(tn < 0.0, _clip01(-c / sa), np.where(tn > 1.0, _clip01((b - c) / sa), sn))
    tn = _clip01(tn)
    point_t, point_s = e <= eps, a <= eps
    if point_t.any() or point_s.any():  # degenerate segments (points)
        sn = np.where(point_t, _clip01(-c / sa), sn)
        tn = np.where(point_t, 0.0, tn)
        tn = np.where(point_s, _clip01(f / se), tn)
        sn = np.where(point_s, 0.0, sn)
    d = (p1 + sn[..., None] * d1) - (p2 + tn[..., None] * d2)
    return np.sqrt((d * d).sum(-1))


def segment_distance(p1: list[float], q1: list[float], p2: list[float], q2: list[float]) -> float:
    """Closest distance between the segments p1-q1 and p2-q2 ((x, y, z) floats each): :func:`segment_distances` for one
    pair, the same arithmetic in the same order on Python floats (so the same result to the bit), cheaper than numpy for
    a handful of pairs."""
    u, v = (q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]), (q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2])
    return _closest(p1, u, u[0] * u[0] + u[1] * u[1] + u[2] * u[2], p2, v, v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def deepest_overlap(a: list, b: list, radius_sums: list) -> float:
    """``max(radius_sums[i][j] - segment_distance(*a[i], *b[j]))`` over all pairs of segments ``a`` and ``b``
    ([[p, q], ...] of (x, y, z) floats each), with each segment's direction and squared length computed once."""

    def prepared(segs: list) -> list:
        out = []
        for p, q in segs:
            u = (q[0] - p[0], q[1] - p[1], q[2] - p[2])
            out.append((p, u, u[0] * u[0] + u[1] * u[1] + u[2] * u[2]))
        return out

    sb = prepared(b)
    return max(
        r - _closest(p1, u, a1, p2, v, e)
        for (p1, u, a1), radii in zip(prepared(a), radius_sums, strict=True)
        for (p2, v, e), r in zip(sb, radii, strict=True)
    )


def _closest(p1, u, a: float, p2, v, e: float) -> float:
    """Distance between the segments p1 + s u and p2 + t v (s, t in [0, 1]; ``a`` = |u|^2, ``e`` = |v|^2), on floats:
    :func:`segment_distances`' arithmetic, step for step."""
    x1, y1, z1 = p1
    x2, y2, z2 = p2
    ux, uy, uz = u
    vx, vy, vz = v
    rx, ry, rz = x1 - x2, y1 - y2, z1 - z2
    f = vx * rx + vy * ry + vz * rz
    c = ux * rx + uy * ry + uz * rz
    b = ux * vx + uy * vy + uz * vz
    eps = 1e-12
    sa, se = max(a, eps), max(e, eps)
    denom = a * e - b * b
    s = min(max((b * f - c * e) / max(denom, eps), 0.0), 1.0) if denom > eps else 0.0
    t = (b * s + f) / se
    if t < 0.0:  # t outside [0, 1]: clamp it and recompute s for the clamped t
        s, t = min(max(-c / sa, 0.0), 1.0), 0.0
    elif t > 1.0:
        s, t = min(max((b - c) / sa, 0.0), 1.0), 1.0
    if e <= eps:  # degenerate segments (points)
        s, t = min(max(-c / sa, 0.0), 1.0), 0.0
    if a <= eps:
        s, t = 0.0, min(max(f / se, 0.0), 1.0)
    dx = (x1 + s * ux) - (x2 + t * vx)
    dy = (y1 + s * uy) - (y2 + t * vy)
    dz = (z1 + s * uz) - (z2 + t * vz)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def penetration(a: np.ndarray, b: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Penetration depth (N, M) in metres (negative: the gap) between capsules ``a[rows]`` and all of ``b`` (16, 2, 3)
    each."""
    ra, a = (RADII[: len(a)], a) if rows is None else (RADII[rows], a[rows])
    rb = RADII[: len(b)]
    return ra[:, None] + rb[None, :] - segment_distances(a, b)


def apart(a: np.ndarray, b: np.ndarray, rows: np.ndarray | None = None, margin: float = 1e-6) -> bool:
    """Whether capsules ``a[rows]`` and all of ``b`` are certainly apart (every :func:`penetration` below 0): their
    bounding boxes, each grown by its largest radius, are more than ``margin`` apart along some axis. A cheap test
    before the exact one."""
    ra, a = (RADII[: len(a)], a) if rows is None else (RADII[rows], a[rows])
    rb = RADII[: len(b)]
    grow = ra.max() + rb.max() + margin
    return bool(
        ((a.min(axis=(0, 1)) - b.max(axis=(0, 1)) > grow) | (b.min(axis=(0, 1)) - a.max(axis=(0, 1)) > grow)).any()
    )
