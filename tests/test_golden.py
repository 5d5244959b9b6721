"""Golden summaries of the showcase and of 60 s of AI-vs-AI play on the shipped models.

A change of motion (strikes, hits, avoidances, reactions, the motion hash) fails here until the golden files are
regenerated on purpose, in the same commit, with the reason in its message:

    FIGHTDEMO_REGEN_GOLDEN=1 pytest tests/test_golden.py

Timings are left out (they move with the host). The motion hash is exact on one CPU family; onnxruntime's int8
kernels may round differently on another (docs/results.md says where it was measured).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from fightdemo.game.models import load_models
from fightdemo.game.runner import run
from fightdemo.input.script import ScriptInput, random_script

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).parent / "golden"
TIMING_KEYS = ("step_ms_median", "step_ms_p95")

RUNS = {
    "showcase": dict(script=lambda: ScriptInput(ROOT / "assets/scripts/showcase.toml"), seed=0, ai_both=False),
    "ai_vs_ai_60s": dict(script=lambda: ScriptInput(random_script(60, seed=0)), seed=0, ai_both=True),
}


def summary_of(name: str) -> dict:
    spec = RUNS[name]
    s = run(spec["script"](), load_models(None), seed=spec["seed"], ai_both=spec["ai_both"])
    return json.loads(json.dumps({k: v for k, v in s.items() if k not in TIMING_KEYS}))


@pytest.mark.parametrize("name", sorted(RUNS))
def test_golden_summary(name):
    path = GOLDEN / f"{name}.json"
    got = summary_of(name)
    if os.environ.get("FIGHTDEMO_REGEN_GOLDEN"):
        path.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(path.read_text())
    diff = {k: (want.get(k), got.get(k)) for k in sorted(set(want) | set(got)) if want.get(k) != got.get(k)}
    assert not diff, (
        f"{name}: the motion changed ({len(diff)} fields differ: golden, now): {diff}. If on purpose, regenerate with "
        "FIGHTDEMO_REGEN_GOLDEN=1 pytest tests/test_golden.py and say why in the commit message."
    )
