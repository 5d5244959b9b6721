"""Load a user's skinned glTF 2.0 character (.glb, or .gltf with embedded / side-by-side buffers) for the renderer.

The character is driven by the canonical skeleton through a bone-name map (the same TOML format as the mocap
skeleton maps: a ``[joints]`` table of ``canonical = "their bone"``; a JSON file ``{"joints": {...}}`` works too).
Bones the map does not name (fingers, twist and helper bones) follow their nearest mapped ancestor.

Binding: each mapped bone's bind position comes from its inverse bind matrix. The renderer's skin matrix for
canonical joint c is ``global_c(t) @ C_c`` with ``C_c = R(A_c) S(s) T(-p_c)``: the character is scaled by ``s``
(canonical hips-to-feet height over theirs), each bone is rotated by the swing ``A_c`` that takes its bind
direction (towards its mapped child) onto the canonical rest direction (an A-pose or other rest pose is
straightened onto the canonical T-pose; leaf bones inherit their parent's), and ``p_c`` is the bone's bind
position. So the mesh follows canonical poses with its own proportions kept along each bone.
"""

from __future__ import annotations

import base64
import functools
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fightdemo import ik, quat
from fightdemo.mocap.retarget import SkeletonMap, load_map, skeleton_map
from fightdemo.render.mannequin import MAX_INFLUENCES, Mesh, vertex_normals
from fightdemo.skeleton import CANONICAL, Skeleton, rest_positions

GLB_MAGIC, CHUNK_JSON, CHUNK_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class GltfError(ValueError):
    """A file this loader cannot use; the message says which part and why."""


@dataclass(frozen=True)
class Character:
    """A skinned mesh bound to the canonical skeleton: pass ``mesh`` and ``inverse_bind`` to :class:`Renderer`."""

    mesh: Mesh  # joints index canonical joints
    inverse_bind: np.ndarray  # (21, 4, 4) per canonical joint: C_c above
    scale: float
    bones: dict[str, str]  # their bone -> canonical joint it follows


def _malformed_as_gltf_error(fn):
    """Malformed content (a missing key, an index out of range, a wrong type, a short buffer, bad JSON) raises
    GltfError naming the file and what failed, not whichever exception the lookup happened to raise."""

    @functools.wraps(fn)
    def wrapper(path, *args, **kwargs):
        try:
            return fn(path, *args, **kwargs)
        except GltfError:
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError, struct.error, RecursionError) as e:
            raise GltfError(f"{path}: malformed glTF ({type(e).__name__}: {str(e)[:200]})") from None

    return wrapper


@_malformed_as_gltf_error
def read_gltf(path: str | Path) -> tuple[dict, list[bytes]]:
    """The glTF JSON and its buffers (GLB binary chunk, data URIs or files next to a .gltf)."""
    path = Path(path)
    data = path.read_bytes()
    chunks: list[bytes] = []
    if data[:4] == b"glTF":
        magic, version, length = struct.unpack("<III", data[:12])
        if magic != GLB_MAGIC or version != 2:
            raise GltfError(f"{path}: not a glTF 2.0 binary (version {version})")
        i, doc = 12, None
        while i < min(length, len(data)):
            n, kind = struct.unpack("<II", data[i : i + 8])
            body = data[i + 8 : i + 8 + n]
            if kind == CHUNK_JSON:
                doc = json.loads(body.decode("utf-8"))
            elif kind == CHUNK_BIN:
                chunks.append(body)
            i += 8 + n
        if doc is None:
            raise GltfError(f"{path}: GLB without a JSON chunk")
    else:
        doc = json.loads(data.decode("utf-8"))
    buffers = []
    for k, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            if not chunks:
                raise GltfError(f"{path}: buffer {k} has no uri and there is no GLB binary chunk")
            buffers.append(chunks[0])
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            file = path.parent / uri
            if not file.is_file():  # also keeps out devices (/dev/zero reads forever)
                raise GltfError(f"{path}: buffer {k}: {uri!r} is not a file next to it")
            buffers.append(file.read_bytes())
    return doc, buffers


def accessor(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    """Accessor ``index`` as an array (count, width) (MAT4: (count, 4, 4) row-major), normalized integers as floats."""
    a = doc["accessors"][index]
    dtype = np.dtype(_COMPONENTS[a["componentType"]]).newbyteorder("<")
    width, count = _WIDTH[a["type"]], a["count"]
    if "bufferView" not in a:
        if count * width * dtype.itemsize > sum(len(b) for b in buffers):  # zeros, sized by the file's own data
            raise ValueError(f"accessor {index}: {count} zero values without a bufferView, more than the file's data")
        out = np.zeros((count, width), dtype)
    else:
        view = doc["bufferViews"][a["bufferView"]]
        buf = buffers[view["buffer"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride") or dtype.itemsize * width
        rows = np.ndarray((count, width), dtype, buffer=buf, offset=start, strides=(stride, dtype.itemsize))
        out = np.array(rows)
    if a.get("normalized") and dtype.kind in "iu":
        out = out.astype(np.float32) / np.iinfo(dtype).max
    if a["type"] == "MAT4":
        out = np.swapaxes(out.reshape(count, 4, 4), 1, 2)  # glTF stores matrices column-major
    return out


def _node_parents(doc: dict) -> dict[int, int]:
    return {c: i for i, n in enumerate(doc.get("nodes", [])) for c in n.get("children", [])}


def load_bone_map(path: str | Path) -> SkeletonMap:
    """The bone-name map: TOML ``[joints]`` (as fightdemo/mocap/skeletons/*.toml) or JSON ``{"joints": {canonical:
    bone}}``."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        try:
            joints = json.loads(path.read_text())["joints"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ValueError(f'{path}: a bone map needs {{"joints": {{canonical: bone}}}}: {e}') from e
        return skeleton_map(path, joints, path.stem)
    return load_map(path)


@_malformed_as_gltf_error
def load_character(path: str | Path, bone_map: SkeletonMap | dict[str, str], skel: Skeleton = CANONICAL) -> Character:
    """The first skinned mesh of a glTF file, bound to the canonical skeleton through ``bone_map`` (canonical ->
    bone)."""
    path = Path(path)
    doc, buffers = read_gltf(path)
    joints_map = bone_map.joints if isinstance(bone_map, SkeletonMap) else dict(bone_map)
    nodes = doc.get("nodes", [])
    skinned = [n for n in nodes if "skin" in n and "mesh" in n]
    if not skinned:
        raise GltfError(f"{path}: no skinned mesh (a node with both 'mesh' and 'skin')")
    node = skinned[0]
    skin = doc["skins"][node["skin"]]
    joint_nodes = skin["joints"]
    names = [nodes[j].get("name", f"node{j}") for j in joint_nodes]
    ibm = (
        accessor(doc, buffers, skin["inverseBindMatrices"])
        if "inverseBindMatrices" in skin
        else np.tile(np.eye(4), (len(joint_nodes), 1, 1))
    )
    bind = np.linalg.inv(ibm.astype(float))  # bind global transform of each skin joint
    missing = [bone for bone in joints_map.values() if bone not in names]
    if missing:
        raise GltfError(f"{path}: bone map names bones the skin does not have: {missing} (skin joints: {names[:40]})")
    canon_of_bone = {bone: c for c, bone in joints_map.items()}
    # each skin joint follows its nearest mapped ancestor (itself when mapped)
    parents = _node_parents(doc)
    follows = np.full(len(joint_nodes), -1)
    for k, n in enumerate(joint_nodes):
        cur = n
        while cur is not None:
            name = nodes[cur].get("name", f"node{cur}")
            if name in canon_of_bone:
                follows[k] = skel.index(canon_of_bone[name])
                break
            cur = parents.get(cur)
    if (follows < 0).any():
        root = skel.names[0]
        follows[follows < 0] = skel.index(root)  # bones above the mapped hips (an armature root) follow the hips
    positions, normals, jidx, weights, indices = _primitives(doc, buffers, doc["meshes"][node["mesh"]], path)
    vertex_joints = follows[jidx]
    inverse_bind = _binding(bind, names, joints_map, skel)
    scale = float(np.linalg.norm(inverse_bind[skel.index(skel.names[0]), :3, 0]))
    mesh = Mesh(
        positions.astype(np.float32),
        normals.astype(np.float32),
        vertex_joints.astype(np.uint8),
        weights.astype(np.float32),
        indices.astype(np.uint32),
    )
    return Character(mesh, inverse_bind, scale, {names[k]: skel.names[follows[k]] for k in range(len(names))})


def _primitives(doc: dict, buffers: list[bytes], mesh: dict, path: Path) -> tuple[np.ndarray, ...]:
    pos, nrm, jnt, wgt, idx = [], [], [], [], []
    base = 0
    for k, prim in enumerate(mesh.get("primitives", [])):
        if prim.get("mode", 4) != 4:
            continue  # points / lines: nothing to shade
        att = prim["attributes"]
        if "JOINTS_0" not in att or "WEIGHTS_0" not in att:
            raise GltfError(f"{path}: primitive {k} has no JOINTS_0 / WEIGHTS_0 (not skinned)")
        p = accessor(doc, buffers, att["POSITION"]).astype(float)
        i = (
            accessor(doc, buffers, prim["indices"]).reshape(-1, 3).astype(np.int64)
            if "indices" in prim
            else np.arange(len(p)).reshape(-1, 3)
        )
        if i.size and not 0 <= i.min() <= i.max() < len(p):  # the GPU would read past the vertices
            raise GltfError(f"{path}: primitive {k}: vertex index {int(i.max())} out of range ({len(p)} vertices)")
        n = accessor(doc, buffers, att["NORMAL"]).astype(float) if "NORMAL" in att else vertex_normals(p, i)
        w = accessor(doc, buffers, att["WEIGHTS_0"]).astype(float)
        w = w / np.maximum(w.sum(1, keepdims=True), 1e-12)
        pos.append(p)
        nrm.append(n)
        jnt.append(accessor(doc, buffers, att["JOINTS_0"]).astype(np.int64)[:, :MAX_INFLUENCES])
        wgt.append(w[:, :MAX_INFLUENCES])
        idx.append(i + base)
        base += len(p)
    if not pos:
        raise GltfError(f"{path}: the skinned mesh has no triangle primitives")
    return tuple(np.concatenate(x) for x in (pos, nrm, jnt, wgt, idx))


def _binding(bind: np.ndarray, names: list[str], joints_map: dict[str, str], skel: Skeleton) -> np.ndarray:
    """C_c (J, 4, 4) per canonical joint (identity where unmapped)."""
    rest = rest_positions(skel)
    theirs = {c: bind[names.index(b), :3, 3] for c, b in joints_map.items()}
    feet = [c for c in ("Foot_L", "Foot_R") if c in theirs]
    hips = skel.names[0]
    h_them = theirs[hips][1] - np.mean([theirs[c][1] for c in feet])
    h_ours = rest[skel.index(hips)][1] - np.mean([rest[skel.index(c)][1] for c in feet])
    s = float(h_ours / h_them) if abs(h_them) > 1e-9 else 1.0
    align = quat.identity((len(skel.names),))
    children = {j: [k for k in range(len(skel.names)) if skel.parents[k] == j] for j in range(len(skel.names))}
    for j, name in enumerate(skel.names):  # parents come first in the canonical order
        kids = [k for k in children[j] if skel.names[k] in theirs]
        if name in theirs and kids:
            k = kids[0]
            align[j] = ik.swing_between(theirs[skel.names[k]] - theirs[name], rest[k] - rest[j])
        elif skel.parents[j] >= 0:
            align[j] = align[skel.parents[j]]
    out = np.tile(np.eye(4), (len(skel.names), 1, 1))
    for j, name in enumerate(skel.names):
        if name not in theirs:
            continue
        m = np.eye(4)
        m[:3, :3] = quat.to_matrix(align[j]) * s
        m[:3, 3] = -(m[:3, :3] @ theirs[name])
        out[j] = m
    return out
