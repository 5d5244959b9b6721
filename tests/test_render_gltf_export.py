"""glTF export: a valid GLB (alignment, bounds, LINEAR samplers in seconds) whose animation, evaluated as a glTF
viewer does, skins to the same vertices as the game's renderer, and which the project's own loader reads back."""

import json
import struct

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.render.demo import guard_local
from fightdemo.render.gltf import accessor, load_character, read_gltf, world_matrices
from fightdemo.render.gltf_export import fight_gltf, glb, write_fight_glb
from fightdemo.render.mannequin import MannequinParams, build_mannequin, inverse_bind_matrices
from fightdemo.render.pose import pose_from_local
from fightdemo.render.skinning import skin, skin_mesh
from fightdemo.skeleton import CANONICAL
from tests.gltf_synth import write_glb

MESH = build_mannequin(params=MannequinParams(segments=10, ring_step=0.06, cap_rings=2))


def motion(frames: int, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations and positions of a guard swaying and walking, with a stretched forearm (as IK can leave)."""
    poses = []
    for t in range(frames):
        q = guard_local(0.4 * np.sin(0.3 * t + phase))
        q[CANONICAL.index("LowerArm_L")] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), -1.5 + 0.2 * t)
        q[0] = quat.mul(quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.5 * t + phase), q[0])
        poses.append(pose_from_local(q, np.array([0.05 * t + phase, 0.95, -0.02 * t])))
    rot, pos = np.stack([p.rotations for p in poses]), np.stack([p.positions for p in poses])
    pos[:, CANONICAL.index("Hand_L")] += 0.004
    return rot, pos


MOTIONS = [motion(12, 0.0), motion(12, 1.0)]


def animated_skin(doc: dict, buffers: list[bytes], frame: int, fighter: int) -> np.ndarray:
    """Vertices of ``fighter``'s mesh at key ``frame`` as a glTF viewer computes them: channels set the nodes' TRS,
    world matrices from the hierarchy, skin = sum of weight * world(joint) @ inverseBindMatrix."""
    nodes = [dict(n) for n in doc["nodes"]]
    for ch in doc["animations"][0]["channels"]:
        sampler = doc["animations"][0]["samplers"][ch["sampler"]]
        nodes[ch["target"]["node"]][ch["target"]["path"]] = accessor(doc, buffers, sampler["output"])[frame].tolist()
    world, _ = world_matrices("x.glb", {**doc, "nodes": nodes})
    skin_node = next(n for n in nodes if n.get("skin") == fighter)
    sk = doc["skins"][skin_node["skin"]]
    mats = world[sk["joints"]] @ accessor(doc, buffers, sk["inverseBindMatrices"]).astype(float)
    att = doc["meshes"][skin_node["mesh"]]["primitives"][0]["attributes"]
    get = lambda name: accessor(doc, buffers, att[name]).astype(float)  # noqa: E731
    pos, _ = skin(get("POSITION"), get("NORMAL"), get("JOINTS_0").astype(int), get("WEIGHTS_0"), mats)
    return pos


def test_the_animation_skins_as_the_game_draws(tmp_path):
    path = write_fight_glb(tmp_path / "fight.glb", MOTIONS, MESH)
    doc, buffers = read_gltf(path)
    for fighter, (rot, pos) in enumerate(MOTIONS):
        for frame in (0, 7, 11):
            want, _ = skin_mesh(MESH, rot[frame], pos[frame], inverse_bind_matrices())
            np.testing.assert_allclose(animated_skin(doc, buffers, frame, fighter), want, atol=2e-5)


def test_the_glb_is_well_formed(tmp_path):
    data = glb(*fight_gltf(MOTIONS, MESH))
    (tmp_path / "f.glb").write_bytes(data)
    magic, version, length = struct.unpack("<III", data[:12])
    js_len, js_kind = struct.unpack("<II", data[12:20])
    assert (magic, version, length, js_kind) == (0x46546C67, 2, len(data), 0x4E4F534A)
    assert js_len % 4 == 0 and length % 4 == 0
    bin_len, bin_kind = struct.unpack("<II", data[20 + js_len : 28 + js_len])
    assert bin_kind == 0x004E4942 and 28 + js_len + bin_len == len(data)
    doc = json.loads(data[20 : 20 + js_len])
    assert doc["buffers"][0]["byteLength"] <= bin_len
    for view in doc["bufferViews"]:
        assert view["byteOffset"] % 4 == 0 and view["byteOffset"] + view["byteLength"] <= bin_len
        assert "byteStride" not in view  # one accessor per view, tightly packed
    _, buffers = read_gltf(tmp_path / "f.glb")
    att = doc["meshes"][0]["primitives"][0]["attributes"]
    p = accessor(doc, buffers, att["POSITION"])
    a = doc["accessors"][att["POSITION"]]
    assert np.allclose(a["min"], p.min(0)) and np.allclose(a["max"], p.max(0))
    assert doc["accessors"][att["JOINTS_0"]]["componentType"] == 5121  # 4 bytes per vertex: aligned to 4
    assert {s["interpolation"] for s in doc["animations"][0]["samplers"]} == {"LINEAR"}
    times_acc = {s["input"] for s in doc["animations"][0]["samplers"]}
    assert len(times_acc) == 1
    times = accessor(doc, buffers, times_acc.pop()).ravel()
    np.testing.assert_allclose(times, np.arange(12) / 30, rtol=1e-6)
    paths = {(c["target"]["node"], c["target"]["path"]) for c in doc["animations"][0]["channels"]}
    assert len(paths) == 2 * 21 * 2  # rotation and translation of every joint of both fighters
    for sk in doc["skins"]:
        ibm = accessor(doc, buffers, sk["inverseBindMatrices"])
        np.testing.assert_allclose(ibm, inverse_bind_matrices(), atol=1e-6)
        assert len(sk["joints"]) == 21 and doc["nodes"][sk["skeleton"]]["name"].endswith(":Hips")
    rot_keys = [
        accessor(doc, buffers, doc["animations"][0]["samplers"][c["sampler"]]["output"])
        for c in doc["animations"][0]["channels"]
        if c["target"]["path"] == "rotation"
    ]
    assert min(float(np.sum(k[1:] * k[:-1], axis=-1).min()) for k in rot_keys) > 0  # LINEAR never goes the long way


def test_our_loader_reads_the_export_back(tmp_path):
    path = write_fight_glb(tmp_path / "fight.glb", MOTIONS, MESH)
    char = load_character(path, {c: f"fighter1:{c}" for c in CANONICAL.names})
    assert char.scale == pytest.approx(1.0, abs=1e-6) and char.mesh.n_vertices == MESH.n_vertices
    rot, pos = MOTIONS[0]
    got, _ = skin_mesh(char.mesh, rot[5], pos[5], char.inverse_bind)
    want, _ = skin_mesh(MESH, rot[5], pos[5], inverse_bind_matrices())
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_a_character_is_exported_in_the_canonical_bind(tmp_path):
    bones, _ = write_glb(tmp_path / "c.glb", root="z_up_cm")
    char = load_character(tmp_path / "c.glb", bones)
    path = write_fight_glb(tmp_path / "fight.glb", MOTIONS[:1], char.mesh, char.inverse_bind)
    doc, buffers = read_gltf(path)
    rot, pos = MOTIONS[0]
    want, _ = skin_mesh(char.mesh, rot[3], pos[3], char.inverse_bind)
    rigid = char.mesh.weights[:, 0] > 0.999  # blended vertices differ a little: the straightening is baked per vertex
    np.testing.assert_allclose(animated_skin(doc, buffers, 3, 0)[rigid], want[rigid], atol=2e-5)


def test_refuses_empty_or_ragged_motion():
    with pytest.raises(ValueError, match="no fighters"):
        fight_gltf([], MESH)
    with pytest.raises(ValueError, match="same number of frames"):
        fight_gltf([MOTIONS[0], (MOTIONS[1][0][:5], MOTIONS[1][1][:5])], MESH)


def test_run_exports_gltf(tmp_path):
    from fightdemo.cli import main

    out = tmp_path / "fight.glb"
    assert main(["run", "--script", "assets/scripts/showcase.toml", "--frames", "4", "--export-gltf", str(out)]) == 0
    doc, buffers = read_gltf(out)
    assert [s["name"] for s in doc["skins"]] == ["fighter1", "fighter2"]
    assert len(accessor(doc, buffers, doc["animations"][0]["samplers"][0]["input"])) == 4


def test_influences_as_gltf_asks():
    from fightdemo.render.gltf_export import influences

    j, w = influences(np.array([[8, 8, 3, 5], [2, 2, 2, 2]]), np.array([[0.3, 0.3, 0.4, 0.0], [0.1, 0.2, 0.3, 0.4]]))
    assert j.tolist() == [[8, 3, 0, 0], [2, 0, 0, 0]]
    np.testing.assert_allclose(w, [[0.6, 0.4, 0, 0], [1.0, 0, 0, 0]], atol=1e-7)
    assert np.all(w.sum(1, dtype=np.float32) == np.float32(1.0))
