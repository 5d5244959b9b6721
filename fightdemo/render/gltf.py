"""Load a user's skinned glTF 2.0 character (.glb, or .gltf with embedded / side-by-side buffers) for the renderer.

The character is driven by the canonical skeleton through a bone-name map (the same TOML format as the mocap
skeleton maps: a ``[joints]`` table of ``canonical = "their bone"``; a JSON file ``{"joints": {...}}`` works too).
Bones the map does not name (fingers, twist and helper bones) follow their nearest mapped ancestor.

Placement: the skin's vertices and inverse bind matrices are in the mesh's own space; the node transforms above the
skin's joints (a Z-up root as COLLADA and Blender exports write, a centimetre armature, a scaled armature node)
take that space to the scene, so the bind pose is placed with ``M = world(joint) @ IBM(joint)`` (the same for every
joint when the nodes stand in the bind pose; otherwise the transform above the top joint). As the glTF specification
says, the transform of the skinned mesh's own node is ignored. The figure is then turned about the
vertical so its left hip lies on +X (it faces +Z like the canonical skeleton).

Binding: each mapped bone's bind position comes from ``M @ inverse(IBM)``. The renderer's skin matrix for
canonical joint c is ``global_c(t) @ C_c`` with ``C_c = R(A_c) S(s) T(-p_c)``: the character is scaled by ``s``
(canonical hips-to-feet height over theirs), each bone is rotated by the swing ``A_c`` that takes its bind
direction (towards its mapped child) onto the canonical rest direction (an A-pose or other rest pose is
straightened onto the canonical T-pose; leaf bones inherit their parent's), and ``p_c`` is the bone's bind
position. So the mesh follows canonical poses with its own proportions kept along each bone.

Every fault of the file (skin without joints, mesh without JOINTS_0/WEIGHTS_0, a primitive that is not triangles,
a sparse, missing or out-of-bounds accessor, a bone map naming a missing bone, ...) raises :class:`GltfError`, one
line naming the file and the part.
"""

from __future__ import annotations

import base64
import binascii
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
_MODES = {
    0: "POINTS",
    1: "LINES",
    2: "LINE_LOOP",
    3: "LINE_STRIP",
    4: "TRIANGLES",
    5: "TRIANGLE_STRIP",
    6: "TRIANGLE_FAN",
}


class GltfError(ValueError):
    """A file this loader cannot use; the message names the file, which part and why."""


@dataclass(frozen=True)
class Character:
    """A skinned mesh bound to the canonical skeleton: pass ``mesh`` and ``inverse_bind`` to :class:`Renderer`."""

    mesh: Mesh  # joints index canonical joints
    inverse_bind: np.ndarray  # (21, 4, 4) per canonical joint: C_c above
    scale: float
    bones: dict[str, str]  # their bone -> canonical joint it follows


def read_gltf(path: str | Path) -> tuple[dict, list[bytes]]:
    """The glTF JSON and its buffers (GLB binary chunk, data URIs or files next to a .gltf)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise GltfError(f"{path}: cannot read: {e.strerror or e}") from None
    chunks: list[bytes] = []
    try:
        if data[:4] == b"glTF":
            doc = _glb_json(path, data, chunks)
        else:
            doc = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as e:  # bad UTF-8 or JSON, or an integer of over 4300 digits
        raise GltfError(f"{path}: not glTF JSON or GLB: {str(e)[:200]}") from None
    if not isinstance(doc, dict):
        raise GltfError(f"{path}: the glTF JSON is not an object")
    buffers = []
    for k, b in enumerate(_list(path, doc, "buffers")):
        uri = b.get("uri") if isinstance(b, dict) else None
        if uri is None:
            if not chunks:
                raise GltfError(f"{path}: buffer {k} has no uri and there is no GLB binary chunk")
            buffers.append(chunks[0])
        elif not isinstance(uri, str):
            raise GltfError(f"{path}: buffer {k}: uri must be a string")
        elif uri.startswith("data:"):
            try:
                buffers.append(base64.b64decode(uri.split(",", 1)[1], validate=True))
            except (IndexError, binascii.Error) as e:
                raise GltfError(f"{path}: buffer {k}: bad data URI: {e}") from None
        else:
            file = path.parent / uri
            if file.exists() and not file.is_file():  # a device (/dev/zero) reads until memory runs out
                raise GltfError(f"{path}: buffer {k}: {uri} is not a regular file")
            try:
                buffers.append(file.read_bytes())
            except OSError as e:
                raise GltfError(f"{path}: buffer {k}: cannot read {uri}: {e.strerror or e}") from None
    return doc, buffers


def _glb_json(path: Path, data: bytes, chunks: list[bytes]):
    if len(data) < 12:
        raise GltfError(f"{path}: GLB header cut short ({len(data)} bytes)")
    magic, version, length = struct.unpack("<III", data[:12])
    if magic != GLB_MAGIC or version != 2:
        raise GltfError(f"{path}: not a glTF 2.0 binary (version {version})")
    i, doc = 12, None
    while i + 8 <= min(length, len(data)):
        n, kind = struct.unpack("<II", data[i : i + 8])
        if i + 8 + n > len(data):
            raise GltfError(f"{path}: GLB chunk at byte {i} runs past the end of the file ({n} bytes)")
        body = data[i + 8 : i + 8 + n]
        if kind == CHUNK_JSON:
            doc = json.loads(body.decode("utf-8"))
        elif kind == CHUNK_BIN:
            chunks.append(body)
        i += 8 + n
    if doc is None:
        raise GltfError(f"{path}: GLB without a JSON chunk")
    return doc


def _list(path: Path, doc: dict, key: str) -> list:
    v = doc.get(key, [])
    if not isinstance(v, list):
        raise GltfError(f"{path}: '{key}' must be a list")
    return v


def _item(path: Path, doc: dict, key: str, index, what: str) -> dict:
    """``doc[key][index]``, checked: a missing or out-of-range reference is one line naming ``what`` refers to it."""
    items = _list(path, doc, key)
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
        raise GltfError(f"{path}: {what} refers to {key} {index!r}, which does not exist ({len(items)} in the file)")
    if not isinstance(items[index], dict):
        raise GltfError(f"{path}: {key} {index} is not an object")
    return items[index]


def accessor(doc: dict, buffers: list[bytes], index: int, path: str | Path = "<gltf>", what: str = "") -> np.ndarray:
    """Accessor ``index`` as an array (count, width) (MAT4: (count, 4, 4) row-major), normalized integers as floats.

    ``what`` names the reference in errors (e.g. "skin 0 inverseBindMatrices"). Sparse accessors and accessors
    without a bufferView are refused: a character's data never needs them and a zero-filled array would hide the
    fault.
    """
    path = Path(path)
    a = _item(path, doc, "accessors", index, what or "a reference")
    where = f"accessor {index} ({what})" if what else f"accessor {index}"
    if "sparse" in a:
        raise GltfError(f"{path}: {where} is sparse, which this loader does not read (re-export without sparse data)")
    ct, kind = a.get("componentType"), a.get("type")
    if not (isinstance(ct, int) and ct in _COMPONENTS and isinstance(kind, str) and kind in _WIDTH):
        raise GltfError(f"{path}: {where}: unknown componentType {a.get('componentType')!r} or type {a.get('type')!r}")
    count = a.get("count")
    if not isinstance(count, int) or isinstance(count, bool) or count < 0:
        raise GltfError(f"{path}: {where}: count must be a whole number, got {count!r}")
    if "bufferView" not in a:
        raise GltfError(f"{path}: {where} has no bufferView (no data)")
    dtype = np.dtype(_COMPONENTS[a["componentType"]]).newbyteorder("<")
    width = _WIDTH[a["type"]]
    view = _item(path, doc, "bufferViews", a["bufferView"], where)
    buffer = view.get("buffer")
    if not isinstance(buffer, int) or not 0 <= buffer < len(buffers):
        raise GltfError(f"{path}: {where}: bufferView {a['bufferView']} refers to buffer {buffer!r}, which is missing")
    buf = buffers[buffer]
    start = _offset(view, "byteOffset") + _offset(a, "byteOffset")
    stride = _offset(view, "byteStride") or dtype.itemsize * width
    size = 0 if count == 0 else stride * (count - 1) + dtype.itemsize * width
    end = min(len(buf), _offset(view, "byteOffset") + _offset(view, "byteLength"))
    if start + size > end or start % dtype.itemsize or stride % dtype.itemsize:
        raise GltfError(
            f"{path}: {where}: {count} x {a['type']} at byte {start} (stride {stride}) does not fit its bufferView "
            f"(ends at byte {end}) or is misaligned"
        )
    out = np.array(np.ndarray((count, width), dtype, buffer=buf, offset=start, strides=(stride, dtype.itemsize)))
    if a.get("normalized") and dtype.kind in "iu":
        out = out.astype(np.float32) / np.iinfo(dtype).max
    if a["type"] == "MAT4":
        out = np.swapaxes(out.reshape(count, 4, 4), 1, 2)  # glTF stores matrices column-major
    return out


def _offset(obj: dict, key: str) -> int:
    v = obj.get(key, 0)
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else 0


def node_matrix(node: dict) -> np.ndarray:
    """A node's local transform (4, 4): its ``matrix`` (column-major), else translation @ rotation @ scale."""
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    m = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    m[:3, :3] = quat.to_matrix(quat.normalize(np.array([w, x, y, z], float))) * np.array(node.get("scale", (1, 1, 1)))
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def world_matrices(path: Path, doc: dict) -> tuple[np.ndarray, dict[int, int]]:
    """Every node's scene transform (N, 4, 4) (the product of its ancestors' and its own) and the parent of each
    child node."""
    nodes = _list(path, doc, "nodes")
    parents: dict[int, int] = {}
    for i, n in enumerate(nodes):
        children = n.get("children", []) if isinstance(n, dict) else []
        if not isinstance(children, list):
            raise GltfError(f"{path}: node {i}: children must be a list of node indices")
        for c in children:
            if not isinstance(c, int) or not 0 <= c < len(nodes) or c in parents:
                raise GltfError(f"{path}: node {i} lists child {c!r}, which is missing or has another parent")
            parents[c] = i
    local = []
    for i, n in enumerate(nodes):
        try:
            local.append(node_matrix(n if isinstance(n, dict) else {}))
        except (TypeError, ValueError, AttributeError, OverflowError) as e:  # (an integer beyond a float)
            raise GltfError(f"{path}: node {i}: bad matrix/translation/rotation/scale: {e}") from None
    world: dict[int, np.ndarray] = {}
    for i in range(len(nodes)):
        chain, cur = [], i
        while cur is not None and cur not in world:
            if cur in chain:
                raise GltfError(f"{path}: node {i}: the node hierarchy has a cycle")
            chain.append(cur)
            cur = parents.get(cur)
        m = world[cur] if cur is not None else np.eye(4)
        for c in reversed(chain):
            m = world[c] = m @ local[c]
    return np.array([world[i] for i in range(len(nodes))]).reshape(-1, 4, 4), parents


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


def load_character(path: str | Path, bone_map: SkeletonMap | dict[str, str], skel: Skeleton = CANONICAL) -> Character:
    """The first skinned mesh of a glTF file, bound to the canonical skeleton through ``bone_map`` (canonical ->
    bone); any fault of the file is a :class:`GltfError`."""
    path = Path(path)
    joints_map = bone_map.joints if isinstance(bone_map, SkeletonMap) else dict(bone_map)
    doc, buffers = read_gltf(path)
    try:
        return _load(path, doc, buffers, joints_map, skel)
    except GltfError:
        raise
    except (KeyError, IndexError, TypeError, AttributeError, ValueError, OverflowError, np.linalg.LinAlgError) as e:
        raise GltfError(f"{path}: malformed glTF ({type(e).__name__}: {e})") from None


def _load(path: Path, doc: dict, buffers: list[bytes], joints_map: dict[str, str], skel: Skeleton) -> Character:
    nodes = _list(path, doc, "nodes")
    skinned = [i for i, n in enumerate(nodes) if isinstance(n, dict) and "skin" in n and "mesh" in n]
    if not skinned:
        raise GltfError(f"{path}: no skinned mesh (a node with both 'mesh' and 'skin')")
    node = nodes[skinned[0]]
    where = f"node {skinned[0]}"
    skin = _item(path, doc, "skins", node["skin"], where)
    joint_nodes = skin.get("joints")
    if not isinstance(joint_nodes, list) or not joint_nodes:
        raise GltfError(f"{path}: skin {node['skin']} has no 'joints' (a skin needs the list of its joint nodes)")
    for j in joint_nodes:
        _item(path, doc, "nodes", j, f"skin {node['skin']} joints")
    names = [nodes[j].get("name", f"node{j}") for j in joint_nodes]
    missing = [bone for bone in joints_map.values() if bone not in names]
    if missing:
        raise GltfError(f"{path}: bone map names bones the skin does not have: {missing} (skin joints: {names[:40]})")
    if "inverseBindMatrices" in skin:
        ibm = accessor(doc, buffers, skin["inverseBindMatrices"], path, f"skin {node['skin']} inverseBindMatrices")
        if ibm.shape != (len(joint_nodes), 4, 4):
            raise GltfError(
                f"{path}: skin {node['skin']}: inverseBindMatrices must be {len(joint_nodes)} MAT4, got {ibm.shape}"
            )
        ibm = ibm.astype(float)
    else:
        ibm = np.tile(np.eye(4), (len(joint_nodes), 1, 1))
    world, parents = world_matrices(path, doc)
    in_skin = set(joint_nodes)
    top = next(j for j in joint_nodes if not _has_ancestor(j, in_skin, parents))
    place = _placement(world, ibm, joint_nodes, top, parents)
    bind_pos = (place @ np.linalg.inv(ibm))[:, :3, 3]
    canon_of_bone = {bone: c for c, bone in joints_map.items()}
    follows = np.full(len(joint_nodes), -1)  # each skin joint follows its nearest mapped ancestor (itself when mapped)
    for k, n in enumerate(joint_nodes):
        cur = n
        while cur is not None:
            name = nodes[cur].get("name", f"node{cur}")
            if name in canon_of_bone:
                follows[k] = skel.index(canon_of_bone[name])
                break
            cur = parents.get(cur)
    follows[follows < 0] = 0  # bones above the mapped hips (an armature root) follow the hips
    positions, normals, jidx, weights, indices = _primitives(
        doc, buffers, _item(path, doc, "meshes", node["mesh"], where), path, len(joint_nodes)
    )
    facing = _facing(bind_pos, names, joints_map)
    bind_pos = bind_pos @ facing[:3, :3].T
    turn = facing @ place
    positions = positions @ turn[:3, :3].T + turn[:3, 3]
    normals = normals @ np.linalg.inv(turn[:3, :3])  # inverse transpose
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    if np.linalg.det(turn[:3, :3]) < 0:  # a mirroring transform turns the triangles inside out
        indices = indices[:, [0, 2, 1]]
    inverse_bind = _binding(path, bind_pos, names, joints_map, skel)
    scale = float(np.linalg.norm(inverse_bind[0, :3, 0]))
    mesh = Mesh(
        positions.astype(np.float32),
        normals.astype(np.float32),
        follows[jidx].astype(np.uint8),
        weights.astype(np.float32),
        indices.astype(np.uint32),
    )
    return Character(mesh, inverse_bind, scale, {names[k]: skel.names[follows[k]] for k in range(len(names))})


def _placement(
    world: np.ndarray, ibm: np.ndarray, joint_nodes: list[int], top: int, parents: dict[int, int]
) -> np.ndarray:
    """The mesh's space to the scene (4, 4): ``world(joint) @ IBM(joint)``, the same for every joint when the nodes
    stand in the bind pose; where they do not (a file saved mid-animation), the transform of the nodes above the
    top joint, taking the inverse bind matrices to be in that space."""
    per_joint = world[joint_nodes] @ ibm
    spread = np.abs(per_joint - per_joint[joint_nodes.index(top)]).max()
    if spread <= 1e-3 * max(1.0, float(np.abs(per_joint[:, :3, 3]).max())):
        return per_joint[joint_nodes.index(top)]
    return world[parents[top]] if top in parents else np.eye(4)


def _has_ancestor(node: int, among: set[int], parents: dict[int, int]) -> bool:
    cur = parents.get(node)
    while cur is not None:
        if cur in among:
            return True
        cur = parents.get(cur)
    return False


def _facing(bind_pos: np.ndarray, names: list[str], joints_map: dict[str, str]) -> np.ndarray:
    """The turn about +Y (4, 4) that puts the left hip on +X, so the figure faces +Z as the canonical skeleton does."""
    side = bind_pos[names.index(joints_map["UpperLeg_L"])] - bind_pos[names.index(joints_map["UpperLeg_R"])]
    m = np.eye(4)
    if np.hypot(side[0], side[2]) > 1e-9:
        yaw = np.arctan2(side[2], side[0])
        c, s = np.cos(yaw), np.sin(yaw)
        m[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    return m


def _primitives(doc: dict, buffers: list[bytes], mesh: dict, path: Path, n_joints: int) -> tuple[np.ndarray, ...]:
    pos, nrm, jnt, wgt, idx = [], [], [], [], []
    base = 0
    prims = mesh.get("primitives")
    if not isinstance(prims, list) or not prims:
        raise GltfError(f"{path}: the skinned mesh has no primitives")
    for k, prim in enumerate(prims):
        mode = prim.get("mode", 4)
        if mode != 4:
            raise GltfError(
                f"{path}: mesh primitive {k} is {_MODES.get(mode, mode)}, not TRIANGLES (re-export triangulated)"
            )
        att = prim.get("attributes", {})
        if "JOINTS_0" not in att or "WEIGHTS_0" not in att:
            raise GltfError(f"{path}: mesh primitive {k} has no JOINTS_0 / WEIGHTS_0 (not skinned)")
        if "POSITION" not in att:
            raise GltfError(f"{path}: mesh primitive {k} has no POSITION")

        def at(name: str, att: dict = att, k: int = k) -> np.ndarray:
            return accessor(doc, buffers, att[name], path, f"primitive {k} {name}")

        p = at("POSITION").astype(float)
        if p.shape[1] != 3:
            raise GltfError(f"{path}: primitive {k} POSITION must be VEC3")
        if "indices" in prim:
            flat = accessor(doc, buffers, prim["indices"], path, f"primitive {k} indices").astype(np.int64).ravel()
        else:
            flat = np.arange(len(p))
        if len(flat) % 3 or (len(flat) and (flat.min() < 0 or flat.max() >= len(p))):
            raise GltfError(f"{path}: primitive {k}: indices are not whole triangles of its {len(p)} vertices")
        i = flat.reshape(-1, 3)
        n = at("NORMAL").astype(float) if "NORMAL" in att else vertex_normals(p, i)
        w = at("WEIGHTS_0").astype(float)
        j = at("JOINTS_0").astype(np.int64)
        if not (len(n) == len(w) == len(j) == len(p)) or w.shape[1] != 4 or j.shape[1] != 4 or n.shape[1] != 3:
            raise GltfError(f"{path}: primitive {k}: NORMAL, JOINTS_0 and WEIGHTS_0 must match POSITION's count")
        used = w > 0
        if (j[used] >= n_joints).any() or (j < 0).any():
            raise GltfError(f"{path}: primitive {k}: JOINTS_0 names joints beyond the skin's {n_joints}")
        j = np.where(used, j, 0)
        w = w / np.maximum(w.sum(1, keepdims=True), 1e-12)
        pos.append(p)
        nrm.append(n)
        jnt.append(j[:, :MAX_INFLUENCES])
        wgt.append(w[:, :MAX_INFLUENCES])
        idx.append(i + base)
        base += len(p)
    return tuple(np.concatenate(x) for x in (pos, nrm, jnt, wgt, idx))


def _binding(path: Path, bind: np.ndarray, names: list[str], joints_map: dict[str, str], skel: Skeleton) -> np.ndarray:
    """C_c (J, 4, 4) per canonical joint (identity where unmapped) from the skin joints' bind positions (J, 3)."""
    rest = rest_positions(skel)
    theirs = {c: bind[names.index(b)] for c, b in joints_map.items()}
    feet = [c for c in ("Foot_L", "Foot_R") if c in theirs]
    hips = skel.names[0]
    h_them = theirs[hips][1] - np.mean([theirs[c][1] for c in feet])
    h_ours = rest[skel.index(hips)][1] - np.mean([rest[skel.index(c)][1] for c in feet])
    if not h_them > 1e-9:
        raise GltfError(
            f"{path}: after the node transforms the feet are not below the hips (hips {h_them:+.3g} above the feet): "
            "the figure is not Y-up, or the bone map swaps bones"
        )
    s = float(h_ours / h_them)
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
