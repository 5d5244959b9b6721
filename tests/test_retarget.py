import numpy as np
import pytest

from fightdemo import quat
from fightdemo.features import KEY_INDEX
from fightdemo.mocap.bvh import BvhError, read_bvh
from fightdemo.mocap.library import import_file, import_library
from fightdemo.mocap.retarget import builtin_maps, detect_map, load_map
from fightdemo.skeleton import CANONICAL
from tests.synthetic import BANDAI_JOINTS, CMU_JOINTS, X, layout_bvh, walk_motion, write

CMU_LENGTHS = {
    "LeftLeg": 1.1,
    "RightLeg": 1.1,
    "LeftFoot": 1.05,
    "RightFoot": 1.05,
    "LeftForeArm": 0.9,
    "RightForeArm": 0.9,
    "LeftHand": 1.1,
    "RightHand": 1.1,
    "Spine1": 1.2,
    "Neck": 0.8,
}
CMU_ENDS = {"Head": np.array([0, 8.0, 0]), "LeftToeBase": np.array([0, 0, 2.0]), "RightToeBase": np.array([0, 0, 2.0])}


def _cmu_and_bandai(tmp_path):
    m120 = walk_motion(3.0, fps=120.0)
    cmu = write(
        tmp_path / "cmu_walk.bvh",
        layout_bvh(
            m120,
            CMU_JOINTS,
            None,
            unit=1 / 0.056444,
            lengths=CMU_LENGTHS,
            end_sites={
                CMU_JOINTS.index(j): v
                for j, v in [(next(k for k in CMU_JOINTS if k[0] == n), e) for n, e in CMU_ENDS.items()]
            },
        ),
    )
    m30 = walk_motion(3.0, fps=30.0)
    bandai = write(tmp_path / "dataset-1_walk_normal_001.bvh", layout_bvh(m30, BANDAI_JOINTS, X, unit=100.0, twist=0.7))
    return m30, cmu, bandai


def test_cmu_and_bandai_layouts_give_the_same_key_joint_trajectories(tmp_path):
    m30, cmu_path, bandai_path = _cmu_and_bandai(tmp_path)
    cmu, bandai = import_file(cmu_path), import_file(bandai_path)
    assert cmu.info["map"] == "cmu" and bandai.info["map"] == "bandai"
    assert (
        cmu.info["source_fps"] == pytest.approx(120, abs=0.01)
        and cmu.fps == 30
        and cmu.frames == bandai.frames == m30.frames
    )
    gc, pc = cmu.global_transforms()
    gb, pb = bandai.global_transforms()
    err = np.linalg.norm(pc[:, KEY_INDEX] - pb[:, KEY_INDEX], axis=-1)
    assert err.max() < 1e-6, f"key joints differ by {err.max() * 100:.1f} cm"  # the issue asks for 2 cm; it is exact
    # and both equal the motion they were made from (up to the ground placement)
    gr, pr = m30.global_transforms()
    shift = np.median(pb[:, 0, 1] - pr[:, 0, 1])
    assert (
        np.abs(pb[..., 1] - shift - pr[..., 1]).max() < 0.01 and np.abs(pb[..., [0, 2]] - pr[..., [0, 2]]).max() < 0.01
    )
    # twist comes through too: hand and foot forward axes agree
    z = np.array([0, 0, 1.0])
    for name in ("Hand_L", "Foot_R", "Head"):
        j = CANONICAL.index(name)
        cos = np.sum(quat.rotate(gc[:, j], z) * quat.rotate(gb[:, j], z), -1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 3.0, name


def test_user_toml_map(tmp_path):
    m30 = walk_motion(2.0)
    names = [
        (
            n.replace("_", "").lower() if n != "joint_Root" else n,
            p and (p.replace("_", "").lower() if p != "joint_Root" else p),
            c,
        )
        for n, p, c in BANDAI_JOINTS
    ]
    path = write(tmp_path / "mine.bvh", layout_bvh(m30, names, X, unit=1.0, twist=-0.4))
    with pytest.raises(BvhError, match="unknown skeleton"):
        import_file(path)
    lines = ["name = 'mine'", "[joints]"] + [f'{c} = "{n}"' for n, _, c in names if c]
    (tmp_path / "mine.toml").write_text("\n".join(lines))
    got = import_file(path, load_map(tmp_path / "mine.toml"))
    _, p = got.global_transforms()
    _, ref = m30.global_transforms()
    assert np.abs((p - p[:, :1]) - (ref - ref[:, :1])).max() < 0.01


def test_map_naming_a_missing_joint_is_refused(tmp_path):
    _, _, bandai = _cmu_and_bandai(tmp_path)
    toml = tmp_path / "bad.toml"
    toml.write_text(
        "\n".join(["[joints]"] + [f'{n} = "{n}"' for n in CANONICAL.names if n != "Hand_L"] + ['Hand_L = "LeftPaw"'])
    )
    with pytest.raises(BvhError, match="unknown joint name 'LeftPaw'"):
        import_file(bandai, load_map(toml))
    toml.write_text('[joints]\nHips = "Hips"\nElbow = "x"\n')
    with pytest.raises(ValueError, match="not canonical joints"):
        load_map(toml)


def test_every_builtin_map_is_detected_by_its_joint_names(tmp_path):
    _, cmu, bandai = _cmu_and_bandai(tmp_path)
    maps = builtin_maps()
    assert {m.name for m in maps} == {"amp", "bandai", "cmu", "deepmimic"}
    assert detect_map(read_bvh(cmu), maps).name == "cmu"
    assert detect_map(read_bvh(bandai), maps).name == "bandai"


def test_folder_import_reports_and_skips_bad_files(tmp_path):
    folder = tmp_path / "clips"
    folder.mkdir()
    _, cmu, bandai = _cmu_and_bandai(folder)
    (folder / "broken.bvh").write_text(bandai.read_text()[:-2000])
    (folder / "notes.bvh").write_text("not motion at all")
    out = tmp_path / "lib"
    entries, errors = import_library([folder], out, jobs=1, progress=False)
    assert sorted(e["name"] for e in entries) == ["cmu_walk", "dataset-1_walk_normal_001"]
    reasons = {e.path.split("/")[-1]: e.reason for e in errors}
    assert "truncated" in reasons["broken.bvh"] and "not a BVH file" in reasons["notes.bvh"]
    assert (out / "index.json").is_file() and len(list(out.glob("*.npz"))) == 2
    assert next(e for e in entries if e["name"].startswith("dataset"))["label"] == "walk"
