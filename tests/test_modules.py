"""The learned avoidance and targeting modules in the game step (one batched call per network per step, chosen in
the layer masks) and ``fightdemo eval modules``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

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
from fightdemo.layout import AVOIDANCE_OUTPUT


class Counting:
    """A network runtime that counts its calls and the rows of each."""

    def __init__(self, net):
        self.net, self.calls, self.outputs = net, [], []

    def run(self, x):
        self.calls.append(len(x))
        y = self.net.run(x)
        self.outputs.append(y[0])
        return y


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
    infos, states = [], []
    for frame in range(frames):
        fs, info = sim.step(fs, [Command.idle(), Command(avoid=frame == 2)], m)
        infos.append(info)
        states.append(fs)
    return fs, infos, states


def test_learned_modules_run_one_call_per_network_per_step(models):
    av, tg = Counting(models.avoidance_net), Counting(models.targeting_net)
    m = replace(choose(models, "learned", "learned"), avoidance_net=av, targeting_net=tg)
    fs, infos, states = _play(m, _strike(models), 20)
    assert all(np.isfinite(f.character.positions).all() for f in fs)
    assert tg.calls == [1]  # the attacker's strike picks its aim once, at the launch
    assert av.calls == [1]  # the defender's avoidance picks its escape once, at the press


def test_learned_avoidance_plays_the_escape_its_network_scores_best(models):
    av = Counting(models.avoidance_net)
    m = replace(choose(models, "learned", "analytic"), avoidance_net=av)
    _, infos, states = _play(m, _strike(models), 6)
    scores = AVOIDANCE_OUTPUT.get(av.outputs[0], "escape")[0, : len(models.escapes)]
    best = models.escapes[int(np.argmax(scores))]
    played = states[2][1].avoid
    assert played == best and best.kind in ("dodge", "block")
    db = models.clips
    assert [e["clip"] for e in infos[2].events if e["type"] == "avoid"] == [db.clips[best.clip]["name"]]
    assert np.array_equal(infos[2].modules[1]["avoid"].series.root, db.future(best.clip, best.frame + 1)[0])
    assert states[5][1].avoid.frame == best.frame + 3  # then played on like a matched clip


def test_an_avoidance_network_without_escapes_is_refused(models, tmp_path):
    import json as _json
    import shutil

    from fightdemo.game.models import sidecar_escapes
    from fightdemo.nets.runtime import ModelError, load_model

    src = models.avoidance_net.path
    shutil.copy(src, tmp_path / "avoidance.onnx")
    side = _json.loads(Path(src).with_suffix(".json").read_text())
    side["training"]["data_summary"]["escape_search"]["escapes"][0][0] = "NoSuchClip"
    (tmp_path / "avoidance.json").write_text(_json.dumps(side))
    net = load_model(tmp_path / "avoidance.onnx", "avoidance", threads=1)
    with pytest.raises(ModelError, match="NoSuchClip"):
        sidecar_escapes(net, models.clips)
    del side["training"]["data_summary"]["escape_search"]
    (tmp_path / "avoidance.json").write_text(_json.dumps(side))
    with pytest.raises(ModelError, match="lists no escapes"):
        sidecar_escapes(load_model(tmp_path / "avoidance.onnx", "avoidance", threads=1), models.clips)


def test_learned_targeting_aims_where_its_network_scores_best(models):
    from fightdemo.game import aims
    from fightdemo.game.escape_duels import Forced
    from fightdemo.layout import TARGETING_OUTPUT

    slot = next(i for i, a in enumerate(aims.AIMS) if a.joint == "Hips" and a.depth > 0 and a.lateral > 0)
    m = replace(choose(models, "matching", "learned"), targeting_net=Forced([slot], TARGETING_OUTPUT.size))
    fs, infos, states = _play(m, _strike(models), 3)
    e = states[0][0].engaged["punch"]
    d = new_fighter(models, np.array([0.2, 0.0, 0.9]), np.pi, seed=1)
    lead = _strike(models).peak - _strike(models).start
    want = aims.aim_point(slot, d.character.positions, d.character.history.root_vel[-1], lead, np.zeros(3))
    assert e.aim == slot and np.allclose(e.target, want)  # aimed at the hips, deeper and sideways
    assert states[2][0].engaged["punch"].aim == slot  # held: no second pick
    analytic = choose(models, "matching", "analytic")
    fa, _, sa = _play(analytic, _strike(models), 3)
    assert sa[0][0].engaged["punch"].aim is None
    assert not np.allclose(sa[0][0].engaged["punch"].target, e.target)
    assert not np.allclose(fa[0].character.positions, fs[0].character.positions)  # another aim, another strike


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
    assert set(report["ai_runs"]) == {"stand-ins", "learned avoidance", "learned targeting", "both learned"}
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


def test_held_out_strikes_come_from_escapes_json_or_aims_json(models, tmp_path):
    from fightdemo.evals.modules import held_out_strikes

    s = _strike(models)
    (tmp_path / "escapes.json").write_text(json.dumps({"held_out": [strike_id(s)]}))
    assert held_out_strikes(models, tmp_path) == [s]
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "aims.json").write_text(json.dumps({"held_out": [strike_id(s)]}))
    assert held_out_strikes(models, tmp_path / "a") == [s]
    with pytest.raises(ValueError, match="no escapes.json or aims.json"):
        held_out_strikes(models, tmp_path / "empty")
