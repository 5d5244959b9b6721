"""Capsule colliders on the canonical skeleton and one vectorised segment-segment distance over all pairs.

16 capsules per fighter: 3 torso (hips-spine, spine-chest, chest-neck), head, and per side upper arm,
forearm, hand, thigh, shin, foot. A capsule is a segment between two joints (or a joint and its end
site) and a radius; radii are typical half-widths of a 1.75 m adult's body parts.
"""

from __future__ import annotations

import numpy as np

from fightdemo import quat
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
# the capsules a strike connects with: forearm + hand for a punch, shin + foot for a kick
STRIKING = {"Hand_L": ("forearm_l", "hand_l"), "Hand_R": ("forearm_r", "hand_r"),
            "Foot_L": ("shin_l", "foot_l"), "Foot_R": ("shin_r", "foot_r")}
STRIKING["all"] = sum(STRIKING.values(), ())
STRIKING_INDEX = {k: np.array([NAMES.index(n) for n in v]) for k, v in STRIKING.items()}


def capsules(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Segment end points (16, 2, 3) of a pose's capsules from global rotations (21, 4) and positions (21, 3)."""
    a = positions[_A]
    b = positions[_B_JOINT] + np.where(_B_END[:, None], quat.rotate(rotations[_B_JOINT], _END), 0.0)
    out = np.empty((len(a), 2, 3))
    out[:, 0], out[:, 1] = a, b
    return out


def segment_distances(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Closest distances (N, M) between segments ``s`` (N, 2, 3) and ``t`` (M, 2, 3), all pairs at once.

    Ericson, Real-Time Collision Detection 5.1.9, with degenerate (point) segments handled by clamping.
    """
    p1, q1 = s[:, None, 0], s[:, None, 1]
    p2, q2 = t[None, :, 0], t[None, :, 1]
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    eps = 1e-12
    sa, se = np.maximum(a, eps), np.maximum(e, eps)
    denom = a * e - b * b
    sn = np.where(denom > eps, np.clip((b * f - c * e) / np.maximum(denom, eps), 0.0, 1.0), 0.0)
    tn = (b * sn + f) / se
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    sn = np.where(tn < 0.0, np.clip(-c / sa, 0.0, 1.0), np.where(tn > 1.0, np.clip((b - c) / sa, 0.0, 1.0), sn))
    tn = np.clip(tn, 0.0, 1.0)
    # degenerate segments (points)
    point_t, point_s = e <= eps, a <= eps
    sn = np.where(point_t, np.clip(-c / sa, 0.0, 1.0), sn)
    tn = np.where(point_t, 0.0, tn)
    tn = np.where(point_s, np.clip(f / se, 0.0, 1.0), tn)
    sn = np.where(point_s, 0.0, sn)
    c1 = p1 + sn[..., None] * d1
    c2 = p2 + tn[..., None] * d2
    d = c1 - c2
    return np.sqrt((d * d).sum(axis=-1))


def penetration(a: np.ndarray, b: np.ndarray, rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> np.ndarray:
    """Penetration depth (N, M) in metres (negative: the gap) between capsules of two fighters (16, 2, 3) each."""
    rows = np.arange(len(a)) if rows is None else rows
    cols = np.arange(len(b)) if cols is None else cols
    return RADII[rows, None] + RADII[None, cols] - segment_distances(a[rows], b[cols])
