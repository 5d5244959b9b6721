import numpy as np

from fightdemo.features import generator_pairs, mirror, world_frames
from fightdemo.layout import GENERATOR_INPUT, GENERATOR_OUTPUT, LAYOUTS, Layout, layout_mismatch
from fightdemo.skeleton import CANONICAL
from tests.synthetic import punch_motion, walk_motion


def test_every_slice_is_named_and_sizes_add_up():
    for lay in LAYOUTS.values():
        names = [p.name for p in lay.parts]
        assert len(set(names)) == len(names) and all(names)
        assert lay.parts[0].start == 0
        assert all(a.stop == b.start for a, b in zip(lay.parts, lay.parts[1:], strict=False))
        assert lay.size == sum(p.size for p in lay.parts)
        assert all(len(p.fields) == p.shape[-1] for p in lay.parts)
        assert Layout.from_json(lay.to_json()) == lay and layout_mismatch(lay, lay.to_json()) is None
    assert GENERATOR_INPUT.size == 13 * 8 + 13 * 11 * 12 + 21 * 12 + 7 * 11
    assert GENERATOR_OUTPUT.size == 21 * 12 + 4 + 3


def test_layout_mismatch_is_explained():
    other = GENERATOR_INPUT.to_json()
    other["parts"][2]["shape"] = [22, 12]
    other["size"] += 12
    assert "size" in layout_mismatch(GENERATOR_INPUT, other)
    other = GENERATOR_INPUT.to_json()
    other["parts"][1]["start"] += 1
    assert "control_keys" in layout_mismatch(GENERATOR_INPUT, other)


def test_straight_walk_control_series_has_expected_root_positions():
    m = walk_motion(6.0, speed=1.2)
    x, y = generator_pairs(m)
    i = 90  # well inside the clip: the window covers i+1-30 .. i+1+30
    root = GENERATOR_INPUT.get(x, "control_root")[i]
    expected_z = 1.2 * (np.arange(-30, 31, 5) + 1) / 30  # samples of C_{i+1} in the root space of frame i
    assert np.allclose(root[:, 1], expected_z, atol=0.01)
    assert np.abs(root[:, 0]).max() < 0.025  # no sideways drift beyond the hips sway (2 cm)
    # facing +Z, up to what is left of the hips yaw swing (0.1 rad) after smoothing
    assert np.allclose(root[:, 2], 0, atol=0.05) and np.allclose(root[:, 3], 1, atol=0.01)
    assert np.allclose(root[:, 5], 1.2, atol=0.05)  # forward velocity
    assert np.allclose(root[:, 6], expected_z, atol=0.02)  # integrated length, negative in the past
    assert np.abs(root[:, 7]).max() < 0.05  # no turning
    upd = GENERATOR_OUTPUT.get(y, "root_update")[i]
    assert abs(upd[1] - 1.2 / 30) < 1e-3 and abs(upd[0]) < 0.01 and abs(upd[2]) < 0.01
    gating = GENERATOR_INPUT.get(x, "gating")[i]
    keys = GENERATOR_INPUT.get(x, "control_keys")[i]
    assert np.allclose(gating, np.linalg.norm(keys[6:, :, 9:12], axis=-1))
    assert gating[:, 0].mean() > 1.0  # the hips move at walking speed


def test_contacts_standing_and_in_the_air():
    stand = punch_motion("L")
    f = world_frames(stand)
    assert f.contacts[:, :2].all() and not f.contacts[:, 2:].any()  # feet planted, hands never on the floor
    jump = punch_motion("L")
    jump.hips = jump.hips + np.array([0.0, 0.3, 0.0]) * (np.arange(jump.frames) >= 30)[:, None]
    c = world_frames(jump).contacts
    assert c[5:25, :2].all() and not c[35:, :2].any()


def test_mirroring_twice_is_identity():
    m = walk_motion(2.0)
    twice = mirror(mirror(m))
    assert np.allclose(twice.rotations, m.rotations) and np.allclose(twice.hips, m.hips)


def test_mirrored_left_punch_is_right_punch():
    left = punch_motion("L")
    _, pos_l = left.global_transforms()
    _, pos_m = mirror(left).global_transforms()
    _, pos_r = punch_motion("R").global_transforms()
    assert np.allclose(pos_m, pos_r, atol=1e-9)
    hand_r, chest = CANONICAL.index("Hand_R"), CANONICAL.index("Chest")
    reach = pos_m[:, hand_r, 2] - pos_m[:, chest, 2]
    assert reach.max() > 0.4  # the right hand now punches forward
    assert (pos_l[:, CANONICAL.index("Hand_L"), 2] - pos_l[:, chest, 2]).max() > 0.4


def test_pose_axes_are_orthonormal_and_velocity_consistent():
    m = walk_motion(2.0)
    x, y = generator_pairs(m)
    pose = GENERATOR_OUTPUT.get(y, "pose")
    fwd, up = pose[..., 3:6], pose[..., 6:9]
    assert np.allclose(np.linalg.norm(fwd, axis=-1), 1, atol=1e-5) and np.allclose(np.sum(fwd * up, -1), 0, atol=1e-5)
    # next pose in the dataset's input equals this row's target (same frame, same root space)
    assert np.allclose(GENERATOR_INPUT.get(x, "pose")[1:], pose[:-1], atol=1e-5)
