"""Synthetic clips for tests: an analytic motion on the canonical skeleton, written out in other layouts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fightdemo import quat
from fightdemo.mocap.bvh import Bvh, from_transforms, write_bvh
from fightdemo.mocap.motion import Motion
from fightdemo.skeleton import CANONICAL, END_OFFSETS, fk

X, Y, Z = np.eye(3)
J = {n: i for i, n in enumerate(CANONICAL.names)}


def walk_rotations(t: np.ndarray, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (T, 21, 4) and hips (T, 3) of a stylised walk along +Z at ``speed`` m/s."""
    w = 2 * np.pi * 1.0 * t
    rot = quat.identity((len(t), len(CANONICAL.names)))
    rot[:, J["Hips"]] = quat.from_axis_angle(Y, 0.1 * np.sin(w))
    rot[:, J["Spine"]] = quat.from_axis_angle(Y, -0.08 * np.sin(w))
    rot[:, J["Head"]] = quat.from_axis_angle(X, 0.1 * np.sin(2 * w))
    for side, sign in (("L", 1.0), ("R", -1.0)):
        phase = w if side == "L" else w + np.pi
        rot[:, J[f"UpperLeg_{side}"]] = quat.from_axis_angle(X, -0.45 * np.sin(phase))
        rot[:, J[f"LowerLeg_{side}"]] = quat.from_axis_angle(X, 0.35 + 0.35 * np.sin(phase + 1.2))
        rot[:, J[f"Foot_{side}"]] = quat.from_axis_angle(X, -0.15 * np.sin(phase))
        arm_down = quat.from_axis_angle(Z, -sign * 1.25)
        swing = quat.from_axis_angle(X, 0.4 * np.sin(phase + np.pi))
        rot[:, J[f"UpperArm_{side}"]] = quat.mul(swing, arm_down)
        rot[:, J[f"LowerArm_{side}"]] = quat.from_axis_angle(Y, -sign * (0.5 + 0.2 * np.sin(phase)))
        rot[:, J[f"Hand_{side}"]] = quat.from_axis_angle(X, 0.2 * np.sin(phase))
    hips = np.stack([0.02 * np.sin(w), 0.88 + 0.02 * np.cos(2 * w), speed * t], axis=-1)
    return rot, hips


def walk_motion(seconds: float = 4.0, fps: float = 30.0, speed: float = 1.0) -> Motion:
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    rot, hips = walk_rotations(t, speed)
    return Motion("synthetic_walk", rot, hips, fps=fps, source="synthetic", info={"label": "walk"})


def punch_motion(side: str = "L", seconds: float = 2.0, fps: float = 30.0) -> Motion:
    """Standing still, one arm punching straight forward (+Z) and back, once per second."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    sign = 1.0 if side == "L" else -1.0
    other = "R" if side == "L" else "L"
    extend = 0.5 - 0.5 * np.cos(2 * np.pi * t)  # 0 guard .. 1 extended
    rot = quat.identity((len(t), len(CANONICAL.names)))
    rot[:, J[f"UpperArm_{side}"]] = quat.from_axis_angle(Y, -sign * (np.pi / 2) * (0.55 + 0.45 * extend))
    rot[:, J[f"LowerArm_{side}"]] = quat.from_axis_angle(Y, -sign * 2.2 * (1 - extend))
    rot[:, J[f"UpperArm_{other}"]] = quat.from_axis_angle(Y, sign * (np.pi / 2) * 0.55)
    rot[:, J[f"LowerArm_{other}"]] = quat.from_axis_angle(Y, sign * 2.2)
    hips = np.tile([0.0, 0.9, 0.0], (len(t), 1))
    return Motion(f"synthetic_punch_{side}", rot, hips, fps=fps, source="synthetic", info={"label": "punch"})


def canonical_bvh(m: Motion, scale: float = 100.0) -> Bvh:
    """The motion as a BVH on the canonical skeleton itself (centimetres by default)."""
    ends = {J[k]: v * scale for k, v in END_OFFSETS.items()}
    return from_transforms(
        list(CANONICAL.names),
        list(CANONICAL.parents),
        CANONICAL.offsets * scale,
        m.rotations,
        m.hips * scale,
        m.fps,
        end_sites=ends,
    )


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-9:
        return quat.identity() if c > 0 else quat.from_axis_angle(np.cross(a, Z if abs(a[2]) < 0.9 else X), np.pi)
    return quat.from_axis_angle(axis, np.arctan2(s, c))


def layout_bvh(
    m: Motion,
    joints: list[tuple[str, str | None, str | None]],
    bone_axis: np.ndarray | None,
    unit: float,
    lengths: dict[str, float] | None = None,
    twist: float = 0.0,
    end_sites: dict | None = None,
) -> Bvh:
    """The canonical motion written on another skeleton layout.

    ``joints``: (source name, source parent, canonical joint or None) in hierarchy order. Each source bone
    points along ``bone_axis`` in its own rest frame (Bandai style) or, when None, along the canonical rest
    direction (a T-pose like CMU's). ``twist`` (radians) rotates every rest frame about its bone, so the
    retargeter cannot rely on matching local axes. ``lengths`` scales canonical bones per source joint.
    """
    names = [n for n, _, _ in joints]
    parents = [names.index(p) if p else -1 for _, p, _ in joints]
    canon_of = {n: c for n, _, c in joints}
    rest_can = fk(CANONICAL.parents, CANONICAL.offsets, quat.identity((len(CANONICAL.names),)), np.zeros(3))[1]
    grot_can, _ = m.global_transforms()

    def has_mapped_below(k: int) -> bool:
        return any(canon_of.get(names[i]) or has_mapped_below(i) for i, p in enumerate(parents) if p == k)

    def canon_point(n: str) -> np.ndarray:
        c = canon_of.get(n)
        if c:
            return rest_can[J[c]]
        k = names.index(n)
        if parents[k] < 0:  # an unmapped root (Bandai's joint_Root) sits where its child starts
            return canon_point(names[next(i for i, p in enumerate(parents) if p == k)])
        parent = canon_point(names[parents[k]])
        kids = [i for i, p in enumerate(parents) if p == k and (canon_of.get(names[i]) or has_mapped_below(i))]
        if kids:  # an intermediate joint: a tenth of the way to its mapped child
            return 0.9 * parent + 0.1 * canon_point(names[kids[0]])
        grand = canon_point(names[parents[parents[k]]])  # a finger: continue the parent's bone
        return parent + 0.04 * (parent - grand) / np.linalg.norm(parent - grand)

    # Rest frame B of each source joint relative to its canonical joint's frame, and offsets.
    frames: dict[str, np.ndarray] = {}
    offsets = np.zeros((len(names), 3))
    for k, n in enumerate(names):
        kids = [i for i, p in enumerate(parents) if p == k]
        owner = (
            canon_of.get(n)
            or next((canon_of[names[q]] for q in [parents[k]] if q >= 0 and canon_of.get(names[q])), None)
            or "Hips"
        )
        d_can = canon_point(names[kids[0]]) - canon_point(n) if kids else np.zeros(3)
        if np.linalg.norm(d_can) < 1e-9:
            d_can = np.array([0.0, 1.0, 0.0])
        if bone_axis is None:
            frames[n] = quat.from_axis_angle(d_can, twist)
        else:
            frames[n] = quat.mul(_align(bone_axis, d_can), quat.from_axis_angle(bone_axis, twist))
        frames[n + "@owner"] = np.array([J[owner]])
    for k, n in enumerate(names):
        if parents[k] < 0:
            continue
        p = names[parents[k]]
        vec = (canon_point(n) - canon_point(p)) * (lengths or {}).get(n, 1.0) * unit
        offsets[k] = quat.rotate(quat.inv(frames[p]), vec)
    g = np.stack([quat.mul(grot_can[:, int(frames[n + "@owner"][0])], frames[n]) for n in names], axis=1)
    local = g.copy()
    for k, p in enumerate(parents):
        if p >= 0:
            local[:, k] = quat.mul(quat.inv(g[:, p]), g[:, k])
    lengths = lengths or {}
    legs = [n for n, _, c in joints if c in ("LowerLeg_L", "Foot_L")]
    src_leg = sum(np.linalg.norm(CANONICAL.offsets[J[canon_of[n]]]) * lengths.get(n, 1.0) for n in legs)
    hips_scale = unit * src_leg / sum(np.linalg.norm(CANONICAL.offsets[J[c]]) for c in ("LowerLeg_L", "Foot_L"))
    return from_transforms(names, parents, offsets, local, m.hips * hips_scale, m.fps, end_sites=end_sites or {})


BANDAI_JOINTS = [("joint_Root", None, None), ("Hips", "joint_Root", "Hips")] + [
    (n, CANONICAL.names[CANONICAL.parents[i]], n) for i, n in enumerate(CANONICAL.names) if i > 0
]

CMU_JOINTS = [
    ("Hips", None, "Hips"),
    ("LHipJoint", "Hips", None),
    ("LeftUpLeg", "LHipJoint", "UpperLeg_L"),
    ("LeftLeg", "LeftUpLeg", "LowerLeg_L"),
    ("LeftFoot", "LeftLeg", "Foot_L"),
    ("LeftToeBase", "LeftFoot", "Toes_L"),
    ("RHipJoint", "Hips", None),
    ("RightUpLeg", "RHipJoint", "UpperLeg_R"),
    ("RightLeg", "RightUpLeg", "LowerLeg_R"),
    ("RightFoot", "RightLeg", "Foot_R"),
    ("RightToeBase", "RightFoot", "Toes_R"),
    ("LowerBack", "Hips", None),
    ("Spine", "LowerBack", "Spine"),
    ("Spine1", "Spine", "Chest"),
    ("Neck", "Spine1", "Neck"),
    ("Neck1", "Neck", None),
    ("Head", "Neck1", "Head"),
    ("LeftShoulder", "Spine1", "Shoulder_L"),
    ("LeftArm", "LeftShoulder", "UpperArm_L"),
    ("LeftForeArm", "LeftArm", "LowerArm_L"),
    ("LeftHand", "LeftForeArm", "Hand_L"),
    ("LeftFingerBase", "LeftHand", None),
    ("LeftHandIndex1", "LeftFingerBase", None),
    ("LThumb", "LeftHand", None),
    ("RightShoulder", "Spine1", "Shoulder_R"),
    ("RightArm", "RightShoulder", "UpperArm_R"),
    ("RightForeArm", "RightArm", "LowerArm_R"),
    ("RightHand", "RightForeArm", "Hand_R"),
    ("RightFingerBase", "RightHand", None),
    ("RightHandIndex1", "RightFingerBase", None),
    ("RThumb", "RightHand", None),
]


def write(path: Path, bvh: Bvh) -> Path:
    write_bvh(path, bvh)
    return path
