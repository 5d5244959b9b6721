"""Write a small skinned GLB for the loader tests: the procedural mannequin in an A-pose, in centimetres, feet on
the floor, with renamed bones, arbitrary bind rotations, an armature root above the hips and an extra finger bone."""

from __future__ import annotations

import json
import struct

import numpy as np

from fightdemo import quat
from fightdemo.render.mannequin import MannequinParams, build_mannequin
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL, fk, hip_height, rest_positions

A_POSE_DEG = 40.0
PARAMS = MannequinParams(segments=10, ring_step=0.06, cap_rings=2)


def a_pose_local() -> np.ndarray:
    q = quat.identity((len(CANONICAL.names),))
    for side, sign in (("_L", 1.0), ("_R", -1.0)):
        q[CANONICAL.index("UpperArm" + side)] = quat.from_axis_angle(
            np.array([0.0, 0.0, 1.0]), np.radians(-sign * A_POSE_DEG)
        )
    return q


def bone_name(canonical: str) -> str:
    return "rig:" + canonical.lower()


def write_glb(path, seed: int = 0) -> tuple[dict, np.ndarray]:
    """Write the GLB; returns the bone map (canonical -> bone) and the canonical mesh it was made from."""
    mesh = build_mannequin(params=PARAMS)
    rest = rest_positions()
    grot, gpos = fk(CANONICAL.parents, CANONICAL.offsets, a_pose_local(), np.zeros(3))
    ib = np.tile(np.eye(4), (len(CANONICAL.names), 1, 1))
    ib[:, :3, 3] = -rest
    pos, nrm = skin_mesh(mesh, grot, gpos, ib)
    lift = np.array([0.0, hip_height() - 0.06, 0.0])
    pos_cm, joints_cm = (pos + lift) * 100.0, (gpos + lift) * 100.0
    # an unmapped finger bone under each hand takes over the hand-only vertices in front of the hand joint
    names = [bone_name(n) for n in CANONICAL.names] + ["rig:finger_l", "rig:finger_r"]
    parents = list(CANONICAL.parents) + [CANONICAL.index("Hand_L"), CANONICAL.index("Hand_R")]
    joints = mesh.joints.astype(np.uint16).copy()
    for k, hand in ((len(CANONICAL.names), "Hand_L"), (len(CANONICAL.names) + 1, "Hand_R")):
        h = CANONICAL.index(hand)
        only = (joints[:, 0] == h) & (mesh.weights[:, 0] > 0.999)
        beyond = only & (np.abs(pos[:, 0]) > np.abs(gpos[h, 0]) + 0.03)
        joints[beyond, 0] = k
    finger_pos = joints_cm[[CANONICAL.index("Hand_L"), CANONICAL.index("Hand_R")]] + np.array(
        [[6.0, 0, 0], [-6.0, 0, 0]]
    )
    bind_pos = np.concatenate([joints_cm, finger_pos])
    rng = np.random.default_rng(seed)
    bind_rot = quat.normalize(
        rng.normal(size=(len(names), 4))
    )  # any bind orientation: the loader must not depend on it
    ibm = []
    for p, q in zip(bind_pos, bind_rot, strict=True):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = quat.to_matrix(q), p
        ibm.append(np.linalg.inv(m).T.reshape(-1))  # column-major
    blobs = [
        pos_cm.astype("<f4"),
        nrm.astype("<f4"),
        joints.astype("<u2"),
        mesh.weights.astype("<f4"),
        mesh.indices.astype("<u4").reshape(-1),
        np.array(ibm, "<f4"),
    ]
    views, offset, bin_ = [], 0, b""
    for b in blobs:
        data = b.tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        bin_ += data + b"\0" * ((-len(data)) % 4)
        offset = len(bin_)
    n = len(pos_cm)
    accessors = [
        {
            "bufferView": 0,
            "componentType": 5126,
            "count": n,
            "type": "VEC3",
            "min": pos_cm.min(0).tolist(),
            "max": pos_cm.max(0).tolist(),
        },
        {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5123, "count": n, "type": "VEC4"},
        {"bufferView": 3, "componentType": 5126, "count": n, "type": "VEC4"},
        {"bufferView": 4, "componentType": 5125, "count": int(mesh.indices.size), "type": "SCALAR"},
        {"bufferView": 5, "componentType": 5126, "count": len(names), "type": "MAT4"},
    ]
    local_t = [bind_pos[j] - (bind_pos[p] if p >= 0 else 0) for j, p in enumerate(parents)]
    nodes = [{"name": nm, "translation": [float(v) for v in t]} for nm, t in zip(names, local_t, strict=True)]
    for j, p in enumerate(parents):
        if p >= 0:
            nodes[p].setdefault("children", []).append(j)
    armature = len(nodes)
    nodes.append({"name": "Armature", "children": [0]})
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [armature, armature + 1]}],
        "nodes": nodes,
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "JOINTS_0": 2, "WEIGHTS_0": 3}, "indices": 4}]}
        ],
        "skins": [{"joints": list(range(len(names))), "inverseBindMatrices": 5, "skeleton": armature}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(bin_)}],
    }
    js = json.dumps(doc).encode()
    js += b" " * ((-len(js)) % 4)
    glb = (
        struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(bin_))
        + struct.pack("<II", len(js), 0x4E4F534A)
        + js
    )
    glb += struct.pack("<II", len(bin_), 0x004E4942) + bin_
    path.write_bytes(glb)
    return {n: bone_name(n) for n in CANONICAL.names if n not in ("Toes_L", "Toes_R")}, mesh
