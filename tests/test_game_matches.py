"""Many matches stepped together (fightdemo.game.matches): bookkeeping, independence of the matches, the CLI."""

import json

import pytest

from fightdemo.cli import main
from fightdemo.game.matches import run_matches
from fightdemo.game.models import load_models
from fightdemo.game.runner import TIMING_KEYS, run
from fightdemo.input.script import ScriptInput, random_script


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


def _untimed(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING_KEYS}


def test_one_match_in_the_runner_is_the_same_run_as_alone(models):
    """A batch of one match is runner.run's batch: the same motion, events and summary."""
    alone = run(ScriptInput(random_script(4, seed=3)), models, seed=3, ai_both=True)
    batched = run_matches([ScriptInput(random_script(4, seed=3))], models, [3], ai_both=True)
    got = batched["matches"][0]
    assert (got["match"], got["seed"]) == (1, 3)
    assert _untimed({k: v for k, v in got.items() if k not in ("match", "seed")}) == _untimed(alone)


def test_matches_are_deterministic_and_kept_apart(models):
    scripts = lambda: [ScriptInput(random_script(3, seed=s)) for s in (5, 6, 7)]  # noqa: E731
    a = run_matches(scripts(), models, [5, 6, 7], ai_both=True)
    b = run_matches(scripts(), models, [5, 6, 7], ai_both=True)
    assert [m["motion_sha256"] for m in a["matches"]] == [m["motion_sha256"] for m in b["matches"]]
    assert len({m["motion_sha256"] for m in a["matches"]}) == 3  # own seeds, own scripts: three different fights
    t = a["totals"]
    assert (t["matches"], t["fighters"], t["frames"]) == (3, 6, 90) and t["finite"]
    assert t["hits"] == sum(m["hits"] for m in a["matches"])


def test_one_seed_per_match(models):
    with pytest.raises(ValueError, match="one seed per match"):
        run_matches([ScriptInput(random_script(1, seed=0))], models, [0, 1])


def test_run_matches_cli(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["run", "--random", "2", "--ai-both", "--matches", "2", "--seed", "4", "--json", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("match   1 (seed 4):") and lines[1].startswith("match   2 (seed 5):")
    assert lines[2].startswith("2 matches (4 fighters), 60 steps")
    assert [m["seed"] for m in json.loads(out.read_text())["matches"]] == [4, 5]
    assert main(["run", "--random", "2", "--matches", "0"]) == 2
    assert "--matches must be at least 1" in capsys.readouterr().err
