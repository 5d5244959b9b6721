"""Write fighters' motion as one glTF 2.0 binary (.glb): a skinned mesh per fighter with its animation, for Blender,
three.js and other tools.

Each fighter is the canonical skeleton as a node hierarchy (``fighter1:Hips`` ...; bind pose = the canonical
T-pose at rest, Y up, metres, facing +Z as glTF expects) with a skin whose inverse bind matrices are the rest
translations, and a mesh node drawing the shared body mesh in the fighter's colour. One animation, ``fight``, keys
every frame (LINEAR, times in seconds) with a rotation and a translation channel per joint, so foot locks and IK
that stretch a bone by a millimetre come out exactly as the game showed them. A ``--character`` mesh is first
skinned into the canonical rest pose, so every file has the same plain bind.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fightdemo import __version__, quat
from fightdemo.render.mannequin import Mesh, inverse_bind_matrices
from fightdemo.render.pose import BLUE, RED
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL, local_from_global, rest_positions

FLOAT, UBYTE, USHORT, UINT = 5126, 5121, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
COLORS = (RED, BLUE)


def rest_mesh(mesh: Mesh, inverse_bind: np.ndarray) -> Mesh:
    """``mesh`` skinned into the canonical rest pose (identity rotations at the rest positions): the bind of the
    exported skin. The mannequin comes back as it is; a loaded character's scale and A-pose straightening are baked
    in."""
    rest = rest_positions()
    pos, nrm = skin_mesh(mesh, quat.identity((len(rest),)), rest, inverse_bind)
    return Mesh(pos.astype(np.float32), nrm.astype(np.float32), mesh.joints, mesh.weights, mesh.indices)


def local_channels(rotations: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint local rotations (T, J, 4) as glTF (x, y, z, w), sign-continuous over time, and local translations
    (T, J, 3) from global rotations (T, J, 4) (w, x, y, z) and positions (T, J, 3)."""
    parents = np.array(CANONICAL.parents)
    local = local_from_global(CANONICAL.parents, rotations)
    flip = np.cumsum(np.sum(local[1:] * local[:-1], axis=-1) < 0, axis=0) % 2  # no long way round between keys
    local[1:] *= np.where(flip, -1.0, 1.0)[..., None]
    trans = positions.copy()
    child = np.flatnonzero(parents >= 0)
    trans[:, child] = quat.rotate(
        quat.inv(rotations[:, parents[child]]), positions[:, child] - positions[:, parents[child]]
    )
    return local[..., [1, 2, 3, 0]], trans


def influences(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Skin influences (V, 4) as glTF asks for them: a joint at most once per vertex (a character's finger bones
    all follow the hand), unused slots joint 0 with weight 0, float32 weights summing to 1."""
    j, w = joints.astype(np.int64).copy(), weights.astype(float).copy()
    for k in range(1, j.shape[1]):
        for i in range(k):
            same = (j[:, i] == j[:, k]) & (w[:, k] > 0)
            w[same, i] += w[same, k]
            w[same, k] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")
    j, w = np.take_along_axis(j, order, 1), np.take_along_axis(w, order, 1)
    j[w <= 0] = 0
    w32 = (w / w.sum(1, keepdims=True)).astype(np.float32)
    w32[:, 0] += np.float32(1.0) - w32.sum(1, dtype=np.float32)  # the float32 rounding onto the largest weight
    return j.astype(np.uint8), w32


class _Bin:
    """The GLB's binary chunk: bufferViews and accessors appended, each view starting on a 4-byte boundary."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None, bounds: bool = False) -> int:
        raw = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target:
            view["target"] = target
        self.data += raw + b"\0" * ((-len(raw)) % 4)
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": len(array), "type": kind}
        if bounds:
            flat = np.asarray(array, float).reshape(len(array), -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def fight_gltf(
    motions: Sequence[tuple[np.ndarray, np.ndarray]],
    mesh: Mesh,
    inverse_bind: np.ndarray | None = None,
    fps: float = 30.0,
    colors: Sequence[tuple[float, float, float]] = COLORS,
) -> tuple[dict, bytes]:
    """The glTF JSON and binary chunk for fighters' motions: per fighter, global rotations (T, 21, 4) (w, x, y, z) and
    positions (T, 21, 3) in metres; ``mesh`` with ``inverse_bind`` (default: the mannequin's) is every fighter's
    body."""
    if not motions:
        raise ValueError("glTF export: no fighters to write")
    frames = len(motions[0][0])
    if frames == 0 or any(len(r) != frames or len(p) != frames for r, p in motions):
        raise ValueError("glTF export: every fighter needs the same number of frames (at least one)")
    body = rest_mesh(mesh, inverse_bind) if inverse_bind is not None else mesh
    names, parents, rest = CANONICAL.names, CANONICAL.parents, rest_positions()
    b = _Bin()
    joints, weights = influences(body.joints, body.weights)
    attributes = {
        "POSITION": b.add(body.positions.astype("<f4"), FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
        "NORMAL": b.add(body.normals.astype("<f4"), FLOAT, "VEC3", ARRAY_BUFFER),
        "JOINTS_0": b.add(joints, UBYTE, "VEC4", ARRAY_BUFFER),
        "WEIGHTS_0": b.add(weights.astype("<f4"), FLOAT, "VEC4", ARRAY_BUFFER),
    }
    small = body.n_vertices <= np.iinfo(np.uint16).max
    indices = body.indices.reshape(-1).astype("<u2" if small else "<u4")
    index_acc = b.add(indices, USHORT if small else UINT, "SCALAR", ELEMENT_ARRAY_BUFFER)
    ibm = b.add(inverse_bind_matrices().transpose(0, 2, 1).astype("<f4"), FLOAT, "MAT4")  # column-major
    times = b.add((np.arange(frames) / fps).astype("<f4"), FLOAT, "SCALAR", bounds=True)
    nodes, meshes, skins, materials, scene, channels, samplers = [], [], [], [], [], [], []
    for k, (rot, pos) in enumerate(motions):
        tag = f"fighter{k + 1}"
        first = len(nodes)
        for j, name in enumerate(names):
            t = rest[j] if parents[j] < 0 else CANONICAL.offsets[j]
            nodes.append({"name": f"{tag}:{name}", "translation": [float(v) for v in t]})
            if parents[j] >= 0:
                nodes[first + parents[j]].setdefault("children", []).append(first + j)
        r, t = local_channels(np.asarray(rot, float), np.asarray(pos, float))
        for j in range(len(names)):
            for path, values, kind in (("rotation", r[:, j], "VEC4"), ("translation", t[:, j], "VEC3")):
                samplers.append(
                    {"input": times, "interpolation": "LINEAR", "output": b.add(values.astype("<f4"), FLOAT, kind)}
                )
                channels.append({"sampler": len(samplers) - 1, "target": {"node": first + j, "path": path}})
        color = colors[k % len(colors)]
        materials.append(
            {
                "name": tag,
                "pbrMetallicRoughness": {
                    "baseColorFactor": [float(c) ** 2.2 for c in color] + [1.0],  # sRGB to linear
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.7,
                },
            }
        )
        meshes.append(
            {"name": tag, "primitives": [{"attributes": attributes, "indices": index_acc, "material": k, "mode": 4}]}
        )
        skins.append(
            {
                "name": tag,
                "joints": list(range(first, first + len(names))),
                "inverseBindMatrices": ibm,
                "skeleton": first,
            }
        )
        nodes.append({"name": tag, "mesh": k, "skin": k})
        scene += [first, len(nodes) - 1]
    doc = {
        "asset": {"version": "2.0", "generator": f"fightdemo {__version__}"},
        "scene": 0,
        "scenes": [{"name": "fight", "nodes": scene}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "skins": skins,
        "animations": [{"name": "fight", "channels": channels, "samplers": samplers}],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.data)}],
    }
    return doc, bytes(b.data)


def glb(doc: dict, binary: bytes) -> bytes:
    """The GLB container: header, JSON chunk padded with spaces, binary chunk padded with zeros (4-byte aligned)."""
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * ((-len(js)) % 4)
    binary += b"\0" * ((-len(binary)) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return b"".join(
        [
            struct.pack("<III", 0x46546C67, 2, total),
            struct.pack("<II", len(js), 0x4E4F534A),
            js,
            struct.pack("<II", len(binary), 0x004E4942),
            binary,
        ]
    )


def write_fight_glb(
    path: str | Path,
    motions: Sequence[tuple[np.ndarray, np.ndarray]],
    mesh: Mesh,
    inverse_bind: np.ndarray | None = None,
    fps: float = 30.0,
) -> Path:
    """Write :func:`fight_gltf` as a .glb file; returns its path."""
    path = Path(path)
    path.write_bytes(glb(*fight_gltf(motions, mesh, inverse_bind, fps)))
    return path
