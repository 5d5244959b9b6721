"""Write small skinned glTF files for the loader tests: the procedural mannequin in an A-pose, in centimetres, feet on
the floor, with renamed bones, arbitrary bind rotations, an armature root above the hips and an extra finger bone.

``root`` places the armature as exporters do (a Z-up root, a scale on the armature node, a matrix root): the file's
data is written in the armature's own space, so the loader must apply the root to stand the figure up. ``face_back``
turns the figure itself to face -Z. ``posed`` leaves the joint nodes without their own bind rotations (as a file
saved mid-animation); ``mesh_node`` gives the skinned mesh's node a transform, which the glTF specification says to
ignore.
"""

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
Z_UP = {"rotation": [-np.sin(np.pi / 4), 0.0, 0.0, np.cos(np.pi / 4)]}  # -90 deg about X: the file's +Z goes to +Y
ROOTS = {
    "none": {},
    "z_up_cm": {**Z_UP, "scale": [0.01, 0.01, 0.01]},  # a Blender / COLLADA export in centimetres
    "scaled": {"scale": [2.5, 2.5, 2.5], "translation": [40.0, 0.0, -30.0]},
    "matrix_z_up": {"matrix": [1.0, 0, 0, 0, 0, 0, -1.0, 0, 0, 1.0, 0, 0, 0, 0, 0, 1.0]},  # as COLLADA2GLTF writes
}


def a_pose_local() -> np.ndarray:
    q = quat.identity((len(CANONICAL.names),))
    for side, sign in (("_L", 1.0), ("_R", -1.0)):
        q[CANONICAL.index("UpperArm" + side)] = quat.from_axis_angle(
            np.array([0.0, 0.0, 1.0]), np.radians(-sign * A_POSE_DEG)
        )
    return q


def bone_name(canonical: str) -> str:
    return "rig:" + canonical.lower()


def bone_map() -> dict[str, str]:
    return {n: bone_name(n) for n in CANONICAL.names if n not in ("Toes_L", "Toes_R")}


def node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    m = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    m[:3, :3] = quat.to_matrix(np.array([w, x, y, z])) * np.array(node.get("scale", (1.0, 1.0, 1.0)))
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def character_gltf(
    seed: int = 0, root: str = "none", posed: bool = False, mesh_node: bool = False, face_back: bool = False
):
    """(glTF JSON, binary buffer, canonical mannequin mesh it was made from)."""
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
    # the data in the armature's own space: the root's inverse undoes its turn and shift; its scale changes the units
    to_file = np.linalg.inv(node_matrix({k: v for k, v in ROOTS[root].items() if k != "scale"}))
    if face_back:
        to_file = to_file @ np.diag([-1.0, 1.0, -1.0, 1.0])
    pos_cm = pos_cm @ to_file[:3, :3].T + to_file[:3, 3]
    nrm = nrm @ np.linalg.inv(to_file[:3, :3])
    bind_pos = bind_pos @ to_file[:3, :3].T + to_file[:3, 3]
    rng = np.random.default_rng(seed)
    bind_rot = quat.normalize(rng.normal(size=(len(names), 4)))  # any bind orientation: the loader must not use it
    bind = np.tile(np.eye(4), (len(names), 1, 1))
    bind[:, :3, :3], bind[:, :3, 3] = quat.to_matrix(bind_rot), bind_pos
    blobs = [
        pos_cm.astype("<f4"),
        nrm.astype("<f4"),
        joints.astype("<u2"),
        mesh.weights.astype("<f4"),
        mesh.indices.astype("<u4").reshape(-1),
        np.linalg.inv(bind).transpose(0, 2, 1).reshape(len(names), 16).astype("<f4"),  # column-major
    ]
    views, bin_ = [], b""
    for b in blobs:
        data = b.tobytes()
        views.append({"buffer": 0, "byteOffset": len(bin_), "byteLength": len(data)})
        bin_ += data + b"\0" * ((-len(data)) % 4)
    n = len(pos_cm)
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3"},
        {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5123, "count": n, "type": "VEC4"},
        {"bufferView": 3, "componentType": 5126, "count": n, "type": "VEC4"},
        {"bufferView": 4, "componentType": 5125, "count": int(mesh.indices.size), "type": "SCALAR"},
        {"bufferView": 5, "componentType": 5126, "count": len(names), "type": "MAT4"},
    ]
    accessors[0] |= {"min": pos_cm.min(0).tolist(), "max": pos_cm.max(0).tolist()}
    nodes = []
    for j, p in enumerate(parents):
        local = np.linalg.inv(bind[p]) @ bind[j] if p >= 0 else bind[j]
        if posed:  # the parents' bind rotations kept, the joint's own dropped: not the bind pose
            local[:3, :3] = np.eye(3)
        x = quat.from_matrix(local[:3, :3])
        nodes.append(
            {"name": names[j], "translation": local[:3, 3].tolist(), "rotation": [*x[1:].tolist(), float(x[0])]}
        )
        if p >= 0:
            nodes[p].setdefault("children", []).append(j)
    armature = len(nodes)
    nodes.append({"name": "Armature", "children": [0], **ROOTS[root]})
    body = {"name": "body", "mesh": 0, "skin": 0}
    if mesh_node:
        body |= {"translation": [3.0, 1.0, 2.0], "rotation": [0.0, 0.0, 0.5**0.5, 0.5**0.5], "scale": [4.0, 4.0, 4.0]}
    nodes.append(body)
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
    return doc, bin_, mesh


def glb_bytes(doc: dict, bin_: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * ((-len(js)) % 4)
    head = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(bin_))
    return head + struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(bin_), 0x004E4942) + bin_


def write_glb(path, seed: int = 0, **kw) -> tuple[dict, np.ndarray]:
    """Write the GLB; returns the bone map (canonical -> bone) and the canonical mesh it was made from."""
    doc, bin_, mesh = character_gltf(seed, **kw)
    path.write_bytes(glb_bytes(doc, bin_))
    return bone_map(), mesh
