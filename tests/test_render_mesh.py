"""Renderer pieces that need no OpenGL: mannequin mesh, skinning, camera framing, interpolation, PNG."""

import struct
import zlib

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.render.camera import Camera, frame_fighters, orbit
from fightdemo.render.demo import bent_elbow_local, two_fighters
from fightdemo.render.interpolate import interpolate_pose, interpolation_fraction
from fightdemo.render.mannequin import build_mannequin, inverse_bind_matrices
from fightdemo.render.offscreen import all_joint_positions, encode_png
from fightdemo.render.pose import BLUE, RED, FighterPose, pose_from_local
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL, rest_positions

MESH = build_mannequin()
INV_BIND = inverse_bind_matrices()


def _edges(indices: np.ndarray) -> np.ndarray:
    return np.concatenate([indices[:, [0, 1]], indices[:, [1, 2]], indices[:, [2, 0]]]).astype(int)


def test_mesh_arrays_and_weights():
    m = MESH
    assert 5_000 <= m.n_triangles <= 15_000
    assert m.positions.shape == m.normals.shape == (m.n_vertices, 3)
    assert m.joints.shape == m.weights.shape == (m.n_vertices, 4)
    assert m.joints.dtype == np.uint8 and m.weights.dtype == np.float32 and m.indices.dtype == np.uint32
    assert m.indices.max() < m.n_vertices
    np.testing.assert_allclose(m.weights.sum(axis=1), 1.0, atol=1e-5)
    assert (m.weights >= 0).all() and (m.weights.max(axis=1) > 0).all()  # every vertex has a joint
    assert m.joints.max() < len(CANONICAL.names)
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4)
    # blended, not rigid: the elbow, knee, hip and spine regions have vertices on two joints
    for a, b in (
        ("UpperArm_L", "LowerArm_L"),
        ("UpperLeg_R", "LowerLeg_R"),
        ("Hips", "UpperLeg_L"),
        ("Spine", "Chest"),
    ):
        ia, ib = CANONICAL.index(a), CANONICAL.index(b)
        both = ((m.joints == ia) & (m.weights > 0.2)).any(1) & ((m.joints == ib) & (m.weights > 0.2)).any(1)
        assert both.sum() >= 20, (a, b)


def test_mesh_closed_outward_and_on_the_floor():
    m = MESH
    _, counts = np.unique(np.sort(_edges(m.indices), axis=1), axis=0, return_counts=True)
    assert (counts == 2).all()  # watertight: every edge shared by exactly two triangles
    p = m.positions[m.indices].astype(float)
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert 0.03 < volume < 0.12  # counter-clockwise from outside; about a 50-70 kg body
    floor = rest_positions()[CANONICAL.index("Toes_L"), 1] - 0.025
    assert abs(m.positions[:, 1].min() - floor) < 0.01


def test_skinning_rest_pose_is_bind_pose():
    rest = pose_from_local(quat.identity((21,)), np.zeros(3))
    pos, nrm = skin_mesh(MESH, rest.rotations, rest.positions, INV_BIND)
    np.testing.assert_allclose(pos, MESH.positions, atol=1e-6)
    np.testing.assert_allclose(nrm, MESH.normals, atol=1e-5)


def test_bent_elbow_and_knee_stay_connected():
    edges = _edges(MESH.indices)
    bind = np.linalg.norm(MESH.positions[edges[:, 0]] - MESH.positions[edges[:, 1]], axis=1)
    q = bent_elbow_local(90.0)
    q[CANONICAL.index("UpperLeg_R")] = quat.from_axis_angle(np.array([1.0, 0, 0]), np.radians(-90))
    q[CANONICAL.index("LowerLeg_R")] = quat.from_axis_angle(np.array([1.0, 0, 0]), np.radians(90))
    p = pose_from_local(q, np.zeros(3))
    pos, _ = skin_mesh(MESH, p.rotations, p.positions, INV_BIND)
    ratio = np.linalg.norm(pos[edges[:, 0]] - pos[edges[:, 1]], axis=1) / bind
    assert ratio.max() < 2.5, ratio.max()
    # the forearm really moved: hand tip vertices now lie in front (+Z) of the elbow
    hand = (MESH.joints[:, 0] == CANONICAL.index("Hand_L")) & (MESH.weights[:, 0] > 0.99)
    elbow = p.positions[CANONICAL.index("LowerArm_L")]
    assert (pos[hand, 2] > elbow[2] + 0.15).all()


def _ndc(cam: Camera, pts: np.ndarray, aspect: float) -> np.ndarray:
    h = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ cam.view_projection(aspect).T
    assert (h[:, 3] > 0).all()
    return h[:, :3] / h[:, 3:]


def test_camera_frames_far_apart_fighters():
    aspect = 16 / 9
    for sep in (1.0, 6.0, 14.0):
        pts = all_joint_positions(two_fighters(0.0, separation=sep))
        cam = frame_fighters(Camera(), pts, aspect)
        ndc = _ndc(cam, pts, aspect)
        assert np.abs(ndc[:, :2]).max() < 0.95, sep
        assert abs(cam.target[0]) < 0.05  # midway
    # smooth follow: a sudden jump apart still keeps both in view on the very next frame
    cam = frame_fighters(Camera(), all_joint_positions(two_fighters(0.0, separation=1.5)), aspect)
    pts = all_joint_positions(two_fighters(0.0, separation=12.0))
    cam2 = frame_fighters(cam, pts, aspect, dt=1 / 30)
    assert np.abs(_ndc(cam2, pts, aspect)[:, :2]).max() <= 1.0 + 1e-6
    assert cam2.distance > cam.distance
    # orbit keeps framing after a yaw change, zoom scales the distance
    cam3 = frame_fighters(orbit(cam2, d_yaw=0.7, zoom_factor=1.5), pts, aspect)
    assert np.abs(_ndc(cam3, pts, aspect)[:, :2]).max() < 0.95
    assert cam3.zoom == 1.5


def test_interpolation_midpoint():
    a = pose_from_local(quat.identity((21,)), np.array([0.0, 1.0, 0.0]), RED)
    q = quat.identity((21,))
    q[0] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(90))
    b = pose_from_local(q, np.array([2.0, 1.0, 0.0]), BLUE)
    mid = interpolate_pose(a, b, 0.5)
    np.testing.assert_allclose(mid.positions, (a.positions + b.positions) / 2)
    expected = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(45))
    np.testing.assert_allclose(np.abs(mid.rotations @ expected), 1.0, atol=1e-9)
    np.testing.assert_allclose(interpolate_pose(a, b, 0.0).positions, a.positions)
    np.testing.assert_allclose(interpolate_pose(a, b, 1.0).rotations, b.rotations, atol=1e-12)
    assert isinstance(mid, FighterPose)
    assert interpolation_fraction(1 / 60) == 0.5 and interpolation_fraction(1.0) == 1.0


def test_png_encoding_roundtrip():
    img = (np.arange(5 * 7 * 3) % 256).astype(np.uint8).reshape(5, 7, 3)
    data = encode_png(img)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    assert (w, h) == (7, 5)
    n = struct.unpack(">I", data[33:37])[0]
    assert data[37:41] == b"IDAT"
    raw = np.frombuffer(zlib.decompress(data[41 : 41 + n]), np.uint8).reshape(5, 1 + 7 * 3)
    assert (raw[:, 0] == 0).all()
    np.testing.assert_array_equal(raw[:, 1:].reshape(5, 7, 3), img)


def test_follow_side_on_turns_smoothly_and_never_flips():
    from fightdemo.render.camera import Camera, follow_side_on, side_on_yaw

    a, b = np.array([0.0, 1.0, 0.0]), np.array([2.0, 1.0, 0.0])
    cam = follow_side_on(Camera(yaw=0.3), a, b, dt=None)
    assert cam.yaw == pytest.approx(side_on_yaw(a, b))
    swapped = follow_side_on(cam, b, a, dt=None)  # the fighters swap places: same side, no half turn
    assert abs(np.angle(np.exp(1j * (swapped.yaw - cam.yaw)))) < 1e-9
    part = follow_side_on(Camera(yaw=0.5), a, b, dt=0.1, time_constant=1.0)
    assert 0.0 < part.yaw < 0.5
