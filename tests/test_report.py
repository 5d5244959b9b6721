"""``fightdemo report``: sections run or say why not, docs/results.md and .json are written, rows format the runs."""

from __future__ import annotations

import json
from pathlib import Path

from fightdemo.cli import main
from fightdemo.evals.report import _combat_row, format_report, machine

GOLDEN = Path(__file__).parent / "golden"


def test_report_writes_markdown_and_json(tmp_path, capsys):
    out = tmp_path / "docs" / "results.md"
    assert main(["report", "--quick", "--only", "moves", "generator", "layering", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "report: [1/3] moves ..." in err and "report: [2/3] generator: skipped (no dataset given (--data))" in err
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["quick"] and set(data["sections"]) == {"moves", "generator", "layering"}
    moves = data["sections"]["moves"]["result"]
    assert moves["cut_from_clips"]["punch"] >= 40 and moves["cut_from_clips"]["kick"] >= 15
    text = out.read_text()
    assert "**quick pass**" in text and "Skipped: no clip library given (--clips)." in text
    assert "punches and arm strikes" in text and data["machine"]["cores"] >= 1


def test_combat_rows_read_a_run_summary():
    s = json.loads((GOLDEN / "showcase.json").read_text())
    row = _combat_row("targeting on", "fightdemo run --script assets/scripts/showcase.toml", s)
    assert row.startswith("| targeting on | `fightdemo run") and s["motion_sha256"][:8] in row
    assert f"{s['attacks_launched']} / {s['attacks_in_range']} / {s['attacks_interrupted']}" in row
    r = {
        "quick": False,
        "commit": "abc",
        "started_utc": "now",
        "machine": machine(),
        "sections": {"showcase": {"seconds": 1.0, "result": {"targeting_on": s, "targeting_off": s}}},
    }
    text = format_report(r)
    assert "## showcase (1 s)" in text and text.count("| targeting o") == 2 and "quick pass" not in text
    soak = {"seconds": 60.0, "frames": 1800, "finite": True, "min_head_above_hips_m": 0.2}
    soak |= {"max_bone_length_error_m": 1e-15, "rss_mb": [100.0, 101.0], "rss_growth_mb": 0.5}
    r["sections"]["soak"] = {"seconds": 2.0, "result": soak}
    assert "1,800 steps, no NaN, head at least 0.20 m above the hips, bone lengths within 1.0e-15 m" in format_report(r)
    for exact, words in ((False, "**saturating** on this CPU"), (True, "exact on this CPU")):
        r["machine"]["int8_matmul_exact"] = exact
        assert words in format_report(r)


def test_the_int8_check_matches_onnxruntime_on_random_products():
    """The saturation probe's verdict holds for ordinary products too: exact CPUs match integer arithmetic."""
    import numpy as np
    import onnxruntime as ort
    from onnx import TensorProto, helper

    from fightdemo.evals.report import int8_matmul_exact

    graph = helper.make_graph(
        [helper.make_node("MatMulInteger", ["a", "b"], ["y"])],
        "g",
        [
            helper.make_tensor_value_info("a", TensorProto.UINT8, [4, 256]),
            helper.make_tensor_value_info("b", TensorProto.INT8, [256, 8]),
        ],
        [helper.make_tensor_value_info("y", TensorProto.INT32, [4, 8])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    a = rng.integers(128, 256, (4, 256)).astype(np.uint8)
    b = rng.integers(64, 128, (256, 8)).astype(np.int8)
    same = bool((sess.run(None, {"a": a, "b": b})[0] == a.astype(np.int64) @ b.astype(np.int64)).all())
    assert same == int8_matmul_exact()


def test_generator_section_carries_the_strike_peaks(tmp_path):
    """The shipped generator on a small synthetic dataset: Table 1 and the strike peaks reach docs/results.md."""
    import sys

    from fightdemo import resources
    from fightdemo.evals.report import QUICK, _generator

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_dataset import make_dataset

    data = make_dataset(tmp_path / "data", clips=6, frames=40)
    res = _generator(resources.models_dir(), str(data), QUICK, tmp_path)
    peaks = res["strike_peaks"]
    assert set(peaks) == {"punch", "kick"} and all(v["clips"] >= 1 for v in peaks.values())
    assert {c["kind"] for c in res["strike_clips"]} == {"punch", "kick"}
    r = {"quick": True, "commit": "abc", "started_utc": "now", "machine": machine()}
    r["sections"] = {"generator": {"seconds": 1.0, "result": res}}
    text = format_report(r)
    k = peaks["kick"]
    assert "Strike peaks" in text and f"| kick | {k['clips']} | {k['ratio_min']:.2f} / {k['ratio_median']:.2f}" in text
