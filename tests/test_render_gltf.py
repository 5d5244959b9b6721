"""glTF/GLB character loader: synthesised A-pose, centimetre GLBs with renamed bones, under the root transforms
exporters write, follow canonical poses like the mannequin; every fault is one GltfError line (exit code 2 in the
CLI)."""

import json

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.cli import main
from fightdemo.render.demo import guard_local
from fightdemo.render.gltf import GltfError, load_bone_map, load_character, read_gltf
from fightdemo.render.mannequin import inverse_bind_matrices
from fightdemo.render.pose import pose_from_local
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL
from tests.gltf_synth import bone_map, character_gltf, glb_bytes, write_glb


@pytest.fixture(scope="module")
def glb(tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / "character.glb"
    bone_map, mesh = write_glb(path)
    return path, bone_map, mesh


def test_glb_parses(glb):
    path, _, mesh = glb
    doc, buffers = read_gltf(path)
    assert len(buffers) == 1 and doc["skins"][0]["joints"] and doc["accessors"][0]["count"] == mesh.n_vertices


def _check_follows(char, mesh):
    q = guard_local(0.3)
    q[CANONICAL.index("LowerArm_L")] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(-100))
    pose = pose_from_local(q, np.array([0.3, 0.95, -0.2]))
    want, _ = skin_mesh(mesh, pose.rotations, pose.positions, inverse_bind_matrices())
    got, normals = skin_mesh(char.mesh, pose.rotations, pose.positions, char.inverse_bind)
    rigid = char.mesh.weights[:, 0] > 0.999
    assert rigid.mean() > 0.3
    np.testing.assert_allclose(got[rigid], want[rigid], atol=2e-4)  # the A-pose is straightened, centimetres scaled
    assert np.abs(got - want).max() < 0.05  # blended vertices: their bind was an A-pose, so they differ a little
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    # normals still point outwards: away from the body's centre line on the torso's flanks
    flank = rigid & (char.mesh.joints[:, 0] == CANONICAL.index("Chest"))
    side = got[flank] - pose.positions[CANONICAL.index("Chest")]
    assert (np.einsum("vi,vi->v", normals[flank][:, [0, 2]], side[:, [0, 2]]) > 0).mean() > 0.9


def test_character_follows_canonical_poses(glb, tmp_path):
    path, bone_map, mesh = glb
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps({"joints": bone_map}))
    char = load_character(path, load_bone_map(map_file))
    assert char.scale == pytest.approx(0.01, rel=1e-6)
    assert char.bones["rig:finger_l"] == "Hand_L" and char.bones["rig:hips"] == "Hips"
    _check_follows(char, mesh)


@pytest.mark.parametrize(
    "root, posed, mesh_node, face_back, scale",
    [
        ("z_up_cm", False, False, False, 1.0),  # Z-up root scaled to metres: the file is in centimetres
        ("matrix_z_up", False, True, False, 0.01),  # COLLADA's matrix root; the mesh node's own transform is ignored
        ("scaled", False, False, False, 0.01 / 2.5),
        ("none", False, False, True, 0.01),  # a figure facing -Z is turned round
        ("z_up_cm", True, False, False, 1.0),  # joint nodes not in the bind pose: the root above them places it
    ],
)
def test_root_transforms_stand_the_figure_up(tmp_path, root, posed, mesh_node, face_back, scale):
    path = tmp_path / "c.glb"
    bones, mesh = write_glb(path, root=root, posed=posed, mesh_node=mesh_node, face_back=face_back)
    char = load_character(path, bones)
    assert char.scale == pytest.approx(scale, rel=1e-5)
    _check_follows(char, mesh)


def _faulty(tmp_path, change) -> str:
    doc, bin_, _ = character_gltf()
    change(doc)
    path = tmp_path / "bad.glb"
    path.write_bytes(glb_bytes(doc, bin_))
    return str(path)


def _prim(doc):
    return doc["meshes"][0]["primitives"][0]


FAULTS = {
    "no joints": (lambda d: d["skins"][0].pop("joints"), "skin 0 has no 'joints'"),
    "empty joints": (lambda d: d["skins"][0].update(joints=[]), "skin 0 has no 'joints'"),
    "no JOINTS_0": (lambda d: _prim(d)["attributes"].pop("JOINTS_0"), "no JOINTS_0 / WEIGHTS_0"),
    "no WEIGHTS_0": (lambda d: _prim(d)["attributes"].pop("WEIGHTS_0"), "no JOINTS_0 / WEIGHTS_0"),
    "lines": (lambda d: _prim(d).update(mode=1), "primitive 0 is LINES, not TRIANGLES"),
    "strip": (lambda d: _prim(d).update(mode=5), "TRIANGLE_STRIP, not TRIANGLES"),
    "sparse": (
        lambda d: d["accessors"][0].update(sparse={"count": 1, "indices": {}, "values": {}}),
        r"accessor 0 \(primitive 0 POSITION\) is sparse",
    ),
    "missing accessor": (lambda d: _prim(d)["attributes"].update(POSITION=99), "refers to accessors 99"),
    "no bufferView": (lambda d: d["accessors"][3].pop("bufferView"), r"accessor 3 \(primitive 0 WEIGHTS_0\) has no"),
    "overrun": (lambda d: d["accessors"][5].update(count=500), "inverseBindMatrices.*does not fit"),
    "bad skin ref": (lambda d: d["nodes"][-1].update(skin=3), "node .* refers to skins 3"),
    "joint index": (lambda d: d["skins"][0].update(joints=[0, 1, 999]), "skin 0 joints refers to nodes 999"),
    "no skinned mesh": (lambda d: d["nodes"][-1].pop("skin"), "no skinned mesh"),
    "cycle": (lambda d: d["nodes"][1].setdefault("children", []).append(0), "has a cycle|another parent"),
    "upside down": (lambda d: d["nodes"][-2].update(rotation=[1.0, 0, 0, 0]), "feet are not below the hips"),
}


@pytest.mark.parametrize("fault", FAULTS)
def test_faults_are_one_clear_line(tmp_path, fault):
    change, message = FAULTS[fault]
    path = _faulty(tmp_path, change)
    with pytest.raises(GltfError, match=message) as e:
        load_character(path, bone_map())
    assert str(e.value).startswith(path) and "\n" not in str(e.value)


def test_bad_maps_and_files(glb, tmp_path):
    path, bone_map, _ = glb
    with pytest.raises(GltfError, match="does not have"):
        load_character(path, {**bone_map, "Head": "rig:nohead"})
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"joints": {"Hips": "a"}}))
    with pytest.raises(ValueError, match="missing"):
        load_bone_map(bad)
    (tmp_path / "x.glb").write_bytes(b"glTF" + b"\x01\x00\x00\x00" + b"\x0c\x00\x00\x00")
    with pytest.raises(GltfError, match="not a glTF 2.0"):
        read_gltf(tmp_path / "x.glb")
    data = path.read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) // 2])
    with pytest.raises(GltfError, match="runs past the end"):
        read_gltf(tmp_path / "cut.glb")
    (tmp_path / "junk.gltf").write_bytes(b"\xff\xfe{")
    with pytest.raises(GltfError, match="not glTF JSON"):
        read_gltf(tmp_path / "junk.gltf")
    with pytest.raises(GltfError, match="cannot read"):
        read_gltf(tmp_path / "absent.glb")


def test_cli_prints_the_fault_and_exits_2(tmp_path, capsys):
    path = _faulty(tmp_path, FAULTS["no joints"][0])
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps({"joints": bone_map()}))
    args = ["--character", path, "--bone-map", str(map_file), "--script", "showcase", "--out", str(tmp_path / "x")]
    assert main(["record", *args]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"fightdemo: error: {path}: skin 0 has no 'joints' (a skin needs the list of its joint nodes)"


def test_character_renders(glb):
    from fightdemo.render.camera import Camera, frame_fighters
    from fightdemo.render.demo import two_fighters
    from fightdemo.render.offscreen import all_joint_positions, create_context
    from fightdemo.render.renderer import Renderer
    from tests.test_render_gl import red_mask

    path, bone_map, _ = glb
    try:
        ctx = create_context()
    except Exception as e:
        pytest.skip(f"no EGL: {e}")
    try:
        char = load_character(path, bone_map)
        r = Renderer(ctx, (200, 150), mesh=char.mesh, inverse_bind=char.inverse_bind)
        fighters = two_fighters(0.2)[:1]
        r.draw(fighters, frame_fighters(Camera(), all_joint_positions(fighters), 200 / 150))
        assert red_mask(r.read_pixels()).sum() > 500
    finally:
        ctx.release()


def test_gltf_with_side_by_side_or_embedded_buffers_and_normalized_weights(tmp_path):
    """The .gltf forms exporters write: a .bin beside the JSON or a data URI; weights as normalized uint16."""
    import base64

    doc, bin_, mesh = character_gltf(root="z_up_cm")
    w = np.frombuffer(bin_, "<f4", count=mesh.n_vertices * 4, offset=doc["bufferViews"][3]["byteOffset"])
    packed = np.round(w.reshape(-1, 4) * 65535).astype("<u2").tobytes()
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(bin_), "byteLength": len(packed)})
    doc["accessors"][3] = {**doc["accessors"][3], "bufferView": len(doc["bufferViews"]) - 1, "componentType": 5123}
    doc["accessors"][3]["normalized"] = True
    bin_ += packed
    doc["buffers"] = [{"byteLength": len(bin_), "uri": "body.bin"}]
    (tmp_path / "body.bin").write_bytes(bin_)
    (tmp_path / "side.gltf").write_text(json.dumps(doc))
    doc["buffers"] = [
        {"byteLength": len(bin_), "uri": "data:application/octet-stream;base64," + base64.b64encode(bin_).decode()}
    ]
    (tmp_path / "embedded.gltf").write_text(json.dumps(doc))
    for name in ("side.gltf", "embedded.gltf"):
        char = load_character(tmp_path / name, bone_map())
        assert char.scale == pytest.approx(1.0, rel=1e-5)
        _check_follows(char, mesh)
    (tmp_path / "body.bin").unlink()
    with pytest.raises(GltfError, match="buffer 0: cannot read body.bin"):
        load_character(tmp_path / "side.gltf", bone_map())
