"""The learned avoidance and targeting modules in the game step (one batched call per network per step, chosen in
the layer masks) and ``fightdemo eval modules``."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from fightdemo.cli import main
from fightdemo.control.attacks import Attack
from fightdemo.evals.modules import Placement, choose, duel, evaluate, table
from fightdemo.evolve import evolve
from fightdemo.game import sim
from fightdemo.game.fighter import Engagement, new_fighter
from fightdemo.game.models import load_models
from fightdemo.game.pairs import strike_id
from fightdemo.input.command import Command


class Counting:
    """A network runtime that counts its calls and the rows of each."""

    def __init__(self, net):
        self.net, self.calls = net, []

    def run(self, x):
        self.calls.append(len(x))
        return self.net.run(x)


@pytest.fixture(scope="module")
def models():
    m = load_models(threads=1)
    assert m.avoidance_net is not None and m.targeting_net is not None, "models/avoidance.onnx, targeting.onnx shipped"
    return m


def _strike(models):
    return next(s for s in models.strikes if s.kind == "punch")


def _play(m, strike, frames: int):
    a = new_fighter(m, np.zeros(3), 0.0)
    a = evolve(a, attacks={"punch": Attack(strike)}, engaged={"punch": Engagement("punch", 0, True, True)})
    fs = [a, new_fighter(m, np.array([0.2, 0.0, 0.9]), np.pi, seed=1)]
    infos = []
    for frame in range(frames):
        fs, info = sim.step(fs, [Command.idle(), Command(avoid=frame == 2)], m)
        infos.append(info)
    return fs, infos


def test_learned_modules_make_the_series_in_one_call_per_network_per_step(models):
    av, tg = Counting(models.avoidance_net), Counting(models.targeting_net)
    m = replace(choose(models, "learned", "learned"), avoidance_net=av, targeting_net=tg)
    fs, infos = _play(m, _strike(models), 20)
    assert all(np.isfinite(f.character.positions).all() for f in fs)
    assert len(tg.calls) >= 10 and all(n == 1 for n in tg.calls)  # the attacker's strike, every step it plays
    assert len(av.calls) >= 10 and all(n == 1 for n in av.calls)  # the defender's avoidance from frame 3 on
    db = models.clips
    after = [i.modules[1]["avoid"][0] for i in infos[4:] if "avoid" in i.modules[1]]
    clip = fs[1].avoid
    assert after and clip is not None and clip.kind == "dodge"
    matched = db.future(clip.clip, clip.frame + 1)
    assert not np.allclose(after[-1].root, matched[0])  # the network's series, not the matched clip's


def test_stand_ins_never_call_the_networks(models):
    av, tg = Counting(models.avoidance_net), Counting(models.targeting_net)
    m = replace(choose(models, "matching", "analytic"), avoidance_net=av, targeting_net=tg)
    _play(m, _strike(models), 8)
    assert av.calls == [] and tg.calls == []


def test_a_duel_reports_the_hit_and_both_motions(models):
    hit, a, d = duel(choose(models, "matching", "analytic"), _strike(models), Placement(0.8, 0.0, 0.0), None)
    assert isinstance(hit, bool) and a.shape == d.shape and a.shape[1:] == (21, 3)


def test_eval_modules_command(models, tmp_path, capsys):
    held = [strike_id(_strike(models))]
    (tmp_path / "pairs.json").write_text(json.dumps({"held_out": held, "pairs": []}))
    report = evaluate(models, tmp_path, per_strike=1, ai_seconds=1.0, progress=False)
    assert report["held_out_strikes"] == held
    for part, key in (("avoidance", "avoid_rate"), ("targeting", "hit_rate")):
        assert set(report[part]["modules"]) >= {"learned"} and all(key in r for r in report[part]["modules"].values())
    assert set(report["ai_runs"]) == {"stand-ins", "learned avoidance", "learned targeting"}
    text = table(report)
    assert "avoid +4" in text and "hit rate" in text and "AI vs AI" in text
    out = tmp_path / "r.json"
    args = ["eval", "modules", "--pairs", str(tmp_path), "--per-strike", "1", "--ai-seconds", "0", "--quiet"]
    assert main([*args, "--json", str(out)]) == 0
    assert "targeting:" in capsys.readouterr().out and "ai_runs" not in json.loads(out.read_text())
    (tmp_path / "pairs.json").write_text(json.dumps({"held_out": ["nothing:Hand_L:3"], "pairs": []}))
    assert main(args) == 2 and "held-out strikes" in capsys.readouterr().err
    with pytest.raises(ValueError, match="avoidance.onnx"):
        evaluate(replace(models, avoidance_net=None), tmp_path, ai_seconds=0, progress=False)
