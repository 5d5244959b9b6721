"""Two fighters in one game: determinism, a pad unplugged mid-fight, and a short AI-vs-AI fight."""

import json
import math

import numpy as np
import pytest

from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import load_models
from fightdemo.game.runner import run
from fightdemo.game.sim import step
from fightdemo.input.command import Command
from fightdemo.input.script import ScriptInput, random_script


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


def test_same_script_and_seed_give_the_same_motion_bit_for_bit(models):
    script = {
        "name": "det",
        "duration": 3.0,
        "fighter1": [{"at": 0.0, "move": [0.0, 0.8]}, {"at": 1.0, "press": "punch"}, {"at": 1.8, "press": "kick"}],
        "fighter2": [{"at": 0.0, "ai": True}],
    }
    a = run(ScriptInput(script), models, seed=4)
    b = run(ScriptInput(script), models, seed=4)
    c = run(ScriptInput(script), models, seed=5)
    assert a["motion_sha256"] == b["motion_sha256"]
    assert a["motion_sha256"] != c["motion_sha256"]  # the seed picks other idle clips and strikes


def test_unplugged_pad_freezes_its_fighter_and_the_game_goes_on(models):
    fs = [new_fighter(models, np.zeros(3), 0.0), new_fighter(models, np.array([0.0, 0.0, 4.0]), np.pi, seed=1)]
    walk = Command(move=(0.0, 1.0))
    for _ in range(20):
        fs, _ = step(fs, [walk, walk], models)
    assert np.linalg.norm(fs[0].goal_velocity) > 0
    gone = Command(move=(0.0, 1.0), punch=True, connected=False)  # what a vanished pad reads: input frozen
    for _ in range(40):
        fs, info = step(fs, [gone, walk], models)
    assert np.linalg.norm(fs[0].goal_velocity) == 0.0 and not fs[0].attacks  # no movement, no attack from the dead pad
    assert np.linalg.norm(fs[1].goal_velocity) > 0  # the other fighter plays on
    assert all(np.isfinite(f.character.positions).all() for f in fs)
    fs, _ = step(fs, [Command(move=(0.0, 1.0), punch=True), walk], models)  # plugged back in, button held: fires once
    assert "punch" in fs[0].attacks


def test_short_ai_versus_ai_fight(models, tmp_path):
    """20 s of AI vs AI: fighters engage, hit and react, never overlap their torsos by 5 cm, no NaN, exact bones."""
    s = run(ScriptInput(random_script(20, seed=11)), models, ai_both=True, seed=11, out=tmp_path / "fight.jsonl")
    assert s["fighters"] == 2 and s["finite"]
    assert s["attacks_launched"] > 3 and s["reactions"] > 0
    assert s["max_torso_penetration_m"] < 0.05
    assert s["bone_length_error_max_m"] < 1e-6
    assert s["stumble_direction_checked"] == s["reactions"] or s["stumble_direction_checked"] == s["reactions"] - 1
    # every hit and block names where it struck: the striking joint, at the defender (the debug overlay draws it there)
    contacts = 0
    for line in (tmp_path / "fight.jsonl").read_text().splitlines():
        row = json.loads(line)
        for e in row["events"]:
            if e["type"] in ("hit", "block"):
                contacts += 1
                x, y, z = e["position"]
                dx, dz = row["fighters"][e["defender"] - 1]["root"]
                assert 0.0 < y < 2.2 and math.hypot(x - dx, z - dz) < 1.2
    assert contacts >= s["reactions"]
