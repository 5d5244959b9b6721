import json

import numpy as np

from fightdemo.cli import main
from fightdemo.dataset import build_dataset, dataset_stats, load_meta
from fightdemo.layout import GENERATOR_INPUT
from fightdemo.mocap.bvh import write_bvh
from tests.synthetic import canonical_bvh, punch_motion, walk_motion


def _library(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    write_bvh(raw / "dataset-1_walk_normal_001.bvh", canonical_bvh(walk_motion(3.0)))
    write_bvh(raw / "Atk_Punch01.bvh", canonical_bvh(punch_motion("L")))
    (raw / "bad.bvh").write_text("HIERARCHY\nROOT a\n{\n")
    assert main(["data", "import", str(raw), "--out", str(tmp_path / "clips"), "--jobs", "1", "--quiet"]) == 0
    return tmp_path / "clips"


def test_build_writes_memmappable_dataset_with_mirrors(tmp_path, capsys):
    clips = _library(tmp_path)
    meta = build_dataset(clips, tmp_path / "ds", progress=False)
    x = np.load(tmp_path / "ds" / "X.npy", mmap_mode="r")
    clip = np.load(tmp_path / "ds" / "clip.npy")
    mirrored = np.load(tmp_path / "ds" / "mirrored.npy")
    assert x.shape == (meta["summary"]["rows"], GENERATOR_INPUT.size) and np.isfinite(x).all()
    assert len(meta["clips"]) == 4 and mirrored.sum() == x.shape[0] // 2
    for k, c in enumerate(meta["clips"]):
        assert (clip[c["start"] : c["start"] + c["rows"]] == k).all()
    assert set(meta["labels"]) == {"walk", "punch"}
    assert meta["summary"]["rows_per_label"]["walk"] == 2 * 90
    assert load_meta(tmp_path / "ds")["layouts"]["input"] == GENERATOR_INPUT.to_json()
    report = dataset_stats(tmp_path / "ds")
    assert "walk" in report and "control_keys" in report
    assert main(["data", "stats", str(tmp_path / "ds")]) == 0
    assert "rows per label" in capsys.readouterr().out


def test_import_cli_reports_the_bad_file(tmp_path, capsys):
    _library(tmp_path)
    err = capsys.readouterr().err
    assert "skipped 1 file" in err and "bad.bvh" in err
    index = json.loads((tmp_path / "clips" / "index.json").read_text())
    assert len(index["clips"]) == 2 and index["errors"][0]["path"].endswith("bad.bvh")


def test_cli_errors_are_messages_not_tracebacks(tmp_path, capsys):
    assert main(["data", "stats", str(tmp_path)]) == 2
    assert "not a dataset" in capsys.readouterr().err
