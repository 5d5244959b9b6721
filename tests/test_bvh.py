import numpy as np
import pytest

from fightdemo import quat
from fightdemo.mocap.bvh import BvhError, read_bvh, write_bvh
from fightdemo.mocap.motion import Motion, resample
from fightdemo.skeleton import fk
from tests.synthetic import canonical_bvh, walk_motion

SIMPLE = """HIERARCHY\r
ROOT root\r
{\r
\tOFFSET 0 0 0\r
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r
\tJOINT arm\r
\t{\r
\t\tOFFSET 1 0 0\r
\t\tCHANNELS 3 Xrotation Yrotation Zrotation\r
\t\tEnd Site\r
\t\t{\r
\t\t\tOFFSET 0 2 0\r
\t\t}\r
\t}\r
}\r
MOTION\r
Frames:\t2\r
Frame Time:\t0.0333333\r
1 2 3 90 0 0 0 0 0\r
0 0 0 0 0 0 0 90 0\r
"""


def test_fk_matches_hand_computed_positions(tmp_path):
    path = tmp_path / "simple.bvh"
    path.write_text(SIMPLE)
    bvh = read_bvh(path)
    assert bvh.names == ["root", "arm"] and bvh.frames == 2 and np.allclose(bvh.end_sites[1], [0, 2, 0])
    rot, pos = bvh.local_transforms()
    grot, gpos = fk(tuple(bvh.parents), pos, rot, pos[:, 0])
    # frame 0: root at (1,2,3) turned 90 deg about Z: the arm's offset +X becomes +Y
    assert np.allclose(gpos[0, 1], [1, 3, 3])
    end0 = gpos[0, 1] + quat.rotate(grot[0, 1], np.array([0, 2.0, 0]))
    assert np.allclose(end0, [-1, 3, 3])  # +Y turned about Z by 90 deg is -X
    # frame 1: arm rotated 90 deg about its Y: end site +Y is unchanged by a Y rotation
    end1 = gpos[1, 1] + quat.rotate(grot[1, 1], np.array([0, 2.0, 0]))
    assert np.allclose(gpos[1, 1], [1, 0, 0]) and np.allclose(end1, [1, 2, 0])


def test_write_read_round_trip_is_exact(tmp_path):
    src = tmp_path / "a.bvh"
    write_bvh(src, canonical_bvh(walk_motion(1.0)))
    first = read_bvh(src)
    write_bvh(tmp_path / "b.bvh", first)
    second = read_bvh(tmp_path / "b.bvh")
    assert second.names == first.names and second.channels == first.channels
    assert np.array_equal(second.motion, first.motion) and np.array_equal(second.offsets, first.offsets)
    assert second.frame_time == first.frame_time


def test_any_rotation_order_reads_back(tmp_path):
    m = walk_motion(0.5)
    for order in ("ZXY", "XYZ", "YZX", "ZYX"):
        from fightdemo.mocap.bvh import from_transforms
        from fightdemo.skeleton import CANONICAL

        bvh = from_transforms(
            list(CANONICAL.names), list(CANONICAL.parents), CANONICAL.offsets, m.rotations, m.hips, 30, order
        )
        write_bvh(tmp_path / f"{order}.bvh", bvh)
        rot, _ = read_bvh(tmp_path / f"{order}.bvh").local_transforms()
        assert np.allclose(np.abs(np.sum(rot * m.rotations, -1)), 1.0, atol=1e-8), order


def test_resample_120_to_30_matches_analytic():
    def analytic(t):
        angle = 1.2 * np.sin(2 * np.pi * 0.7 * t)
        rot = quat.from_axis_angle(np.array([0.3, 1.0, 0.2]), angle)[:, None].repeat(21, 1)
        hips = np.stack([np.sin(t), 0.9 + 0.1 * t, t**2], -1)
        return rot, hips

    t120 = np.arange(241) / 120
    rot, hips = analytic(t120)
    out = resample(Motion("m", rot, hips, fps=120.0), 30.0)
    t30 = np.arange(61) / 30
    rot30, hips30 = analytic(t30)
    assert out.frames == 61 and out.fps == 30.0
    assert np.allclose(np.abs(np.sum(out.rotations * rot30, -1)), 1.0, atol=1e-9)
    assert np.allclose(out.hips, hips30, atol=1e-9)
    # a rate that does not divide evenly (29.9 fps) still lands on the analytic motion closely
    t299 = np.arange(120) / 29.9
    rot, hips = analytic(t299)
    out = resample(Motion("m", rot, hips, fps=29.9), 30.0)
    ref_rot, ref_hips = analytic(np.arange(out.frames) / 30)
    assert np.abs(out.hips - ref_hips).max() < 2e-3
    assert np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(out.rotations * ref_rot, -1)), 0, 1))).max() < 0.5


@pytest.mark.parametrize(
    "mutate, needle",
    [
        (lambda s: s[: s.index("MOTION") + 30], "truncated"),
        (lambda s: s[: s.rindex("\n", 0, len(s) - 2)], "truncated: header says"),
        (lambda s: s.replace("0 0 0 0 0 0 0 90 0", "0 0 0 0 0 0 0 90"), "frame has 8 values"),
        (lambda s: s.replace("0 0 0 0 0 0 0 90 0", "0 0 0 nan 0 0 0 90 0"), "non-finite"),
        (lambda s: s.replace("0 0 0 0 0 0 0 90 0", "0 0 0 inf 0 0 0 90 0"), "non-finite"),
        (lambda s: s.replace("1 2 3 90", "1 2 x 90"), "not a number"),
        (lambda s: "PK\x03\x04 this is a zip", "not a BVH file"),
        (lambda s: "just some text\n", "not a BVH file"),
        (lambda s: s.replace("\t}\r\n}", ""), "not closed"),
    ],
)
def test_malformed_bvh_names_file_and_place(tmp_path, mutate, needle):
    path = tmp_path / "bad.bvh"
    path.write_text(mutate(SIMPLE))
    with pytest.raises(BvhError) as err:
        read_bvh(path)
    assert str(path) in str(err.value) and needle in str(err.value)


def test_errors_name_line_and_frame(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text(SIMPLE.replace("0 0 0 0 0 0 0 90 0", "0 0 0 nan 0 0 0 90 0"))
    with pytest.raises(BvhError) as err:
        read_bvh(path)
    assert err.value.frame == 1 and err.value.line == 20 and "joint 'root'" in str(err.value)
