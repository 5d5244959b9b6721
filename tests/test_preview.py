import pytest

from fightdemo.cli import main
from fightdemo.mocap.bvh import write_bvh
from fightdemo.mocap.preview import peak_frame, preview_poses
from tests.synthetic import canonical_bvh, punch_motion, walk_motion


def test_preview_poses_side_by_side_at_the_peak(tmp_path):
    write_bvh(tmp_path / "a.bvh", canonical_bvh(punch_motion("R")))
    write_bvh(tmp_path / "b.bvh", canonical_bvh(walk_motion(2.0)))
    poses, labels = preview_poses([tmp_path / "a.bvh", tmp_path / "b.bvh"])
    assert len(poses) == 2 and labels[0].startswith("a.bvh")
    assert poses[1].positions[0, 0] - poses[0].positions[0, 0] > 1.5  # second clip to the right
    _, gpos = punch_motion("R").global_transforms()
    assert peak_frame(gpos) in range(len(gpos))


def test_preview_cli_writes_png(tmp_path):
    pytest.importorskip("moderngl")
    from fightdemo.render.offscreen import create_context

    try:
        create_context().release()
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"no EGL context: {e}")
    write_bvh(tmp_path / "a.bvh", canonical_bvh(punch_motion("R")))
    out = tmp_path / "p.png"
    assert main(["data", "preview", str(tmp_path / "a.bvh"), "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
