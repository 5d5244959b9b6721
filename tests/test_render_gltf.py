"""glTF/GLB character loader: a synthesised A-pose, centimetre GLB with renamed bones follows canonical poses like the
mannequin."""

import json

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.render.demo import guard_local
from fightdemo.render.gltf import GltfError, load_bone_map, load_character, read_gltf
from fightdemo.render.mannequin import inverse_bind_matrices
from fightdemo.render.pose import pose_from_local
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL
from tests.gltf_synth import write_glb


@pytest.fixture(scope="module")
def glb(tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / "character.glb"
    bone_map, mesh = write_glb(path)
    return path, bone_map, mesh


def test_glb_parses(glb):
    path, _, mesh = glb
    doc, buffers = read_gltf(path)
    assert len(buffers) == 1 and doc["skins"][0]["joints"] and doc["accessors"][0]["count"] == mesh.n_vertices


def test_character_follows_canonical_poses(glb, tmp_path):
    path, bone_map, mesh = glb
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps({"joints": bone_map}))
    char = load_character(path, load_bone_map(map_file))
    assert char.scale == pytest.approx(0.01, rel=1e-6)
    assert char.bones["rig:finger_l"] == "Hand_L" and char.bones["rig:hips"] == "Hips"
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
