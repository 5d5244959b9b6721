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
