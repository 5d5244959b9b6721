"""The match layer: rules file errors, damage, KO with the right winner, time-out and draw rounds, hit-stop, replays."""

import json
from dataclasses import replace

import numpy as np
import pytest

from fightdemo.game.match import (
    MatchState,
    _score,
    banner,
    buffer_presses,
    down_buttons,
    new_match,
    time_scale,
    with_presses,
)
from fightdemo.game.models import load_models
from fightdemo.game.rules import Rules, RulesError, load_rules, rules_from_dict
from fightdemo.game.runner import run
from fightdemo.input.command import Command, pressed
from fightdemo.input.script import ScriptInput

# fighter 1 walks in and punches every 0.6 s; fighter 2 stands: its first punch lands at frame 124 (torso, 12 damage)
ONE_HIT = {
    "duration": 8.0,
    "fighter1": [{"at": 0.0, "move": [0.0, 0.6]}, {"at": 1.2, "move": [0.0, 0.0]}]
    + [{"at": 1.3 + 0.6 * i, "press": "punch"} for i in range(10)],
}
SHORT = {"rounds": 1, "wins_needed": 1, "round_seconds": 6.0, "intro_seconds": 0.2, "end_seconds": 1.0}


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


def _rules(**match) -> Rules:
    return rules_from_dict({"match": {**SHORT, **match}})


def test_shipped_rules_load_and_rank_regions():
    r = load_rules()
    assert r.wins_needed == 2 and r.rounds == 3
    assert r.damage("head", 5.0, False) > r.damage("torso", 5.0, False) > r.damage("arms", 5.0, False)
    assert r.damage("torso", 5.0, False) > r.damage("legs", 5.0, False)
    assert r.damage("head", 50.0, False) == pytest.approx(r.head * r.max_scale)  # impact speed scales, clamped
    assert r.damage("torso", 5.0, True) == pytest.approx(r.torso * r.chip)  # a blocked hit only chips


@pytest.mark.parametrize(
    "text, message",
    [
        ("[match]\nhealth = -3", "[match] health = -3 is outside"),
        ("[match]\nrounds = 2.5", "[match] rounds: must be an integer"),
        ("[damage]\nhead = 'lots'", "[damage] head: must be a number"),
        ("[damage]\nnose = 3.0", "[damage] unknown key 'nose'"),
        ("[fun]\nx = 1", "unknown table [fun]"),
        ("[match]\nrounds = 1\nwins_needed = 2", "wins_needed = 2 can never be reached"),
        ("[feel]\nhitstop_frames = true", "[feel] hitstop_frames: must be an integer"),
        ("[feel]\ninput_buffer_frames = -1", "[feel] input_buffer_frames = -1 is outside [0, 60]"),
        ("[match\nhealth = 1", "not valid TOML"),
    ],
)
def test_rules_errors_name_file_table_and_key(tmp_path, text, message):
    path = tmp_path / "rules.toml"
    path.write_text(text)
    with pytest.raises(RulesError) as e:
        load_rules(path)
    assert str(path) in str(e.value) and message in str(e.value) and "\n" not in str(e.value)


def test_missing_rules_file_is_one_line(tmp_path):
    with pytest.raises(RulesError, match="cannot read the rules"):
        load_rules(tmp_path / "nope.toml")


def _hit(attacker: int, region: str = "head", speed: float = 5.0, blocked: bool = False) -> dict:
    return {
        "type": "block" if blocked else "hit",
        "attacker": attacker,
        "defender": 3 - attacker,
        "region": region,
        "speed": speed,
        "position": [0.0, 1.5, 1.0],
    }


def test_scoring_combo_sparks_and_hitstop():
    r = Rules()
    s = new_match(r)
    s, _ = _score(s, [_hit(1)], r)
    assert s.health == (r.health, r.health - r.head) and s.hitstop == r.hitstop_frames and s.combo == (1, 0)
    s, _ = _score(MatchState(**{**s.__dict__, "frame": 20}), [_hit(1, "legs")], r)
    assert s.combo == (2, 0) and len(s.sparks) == 2  # unanswered within the combo window
    s, _ = _score(MatchState(**{**s.__dict__, "frame": 30}), [_hit(2, "torso", blocked=True)], r)
    assert s.combo == (2, 0) and s.hitstop == 0 and s.health[0] == pytest.approx(r.health - r.torso * r.chip)
    s, _ = _score(MatchState(**{**s.__dict__, "frame": 40}), [_hit(2, "arms")], r)
    assert s.combo == (0, 1)  # answered: fighter 1's combo ends


def test_scripted_match_ends_in_ko_with_the_right_winner(models, tmp_path):
    out = tmp_path / "ko.jsonl"
    s = run(ScriptInput(ONE_HIT), models, fighters=2, rules=_rules(health=5.0, end_seconds=2.5), out=out)
    m = s["match"]
    assert m["winner"] == 1 and m["rounds"][0]["how"] == "KO" and m["phase"] == "over"
    assert m["health"][1] == 0.0 and m["health"][0] == 5.0
    assert m["result"].startswith("player 1 wins 1-0")
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    ko = next(r["frame"] for r in rows if any(e["type"] == "ko" for e in r["events"]))
    assert s["frames"] == len(rows) < ONE_HIT["duration"] * 30  # the run ends when the match is over
    hips = [r["fighters"][1]["hips_height"] for r in rows[ko:]]
    assert min(hips[-10:]) < 0.45 and max(hips[-10:]) < 0.45  # down, and stays down (no get-up)
    assert all("health" in r["match"] and "timer_s" in r["match"] for r in rows)


def test_time_out_round_goes_to_more_health(models):
    s = run(ScriptInput(ONE_HIT), models, fighters=2, rules=_rules(health=20.0))
    m = s["match"]
    assert m["winner"] == 1 and m["rounds"] == [{"winner": 1, "how": "time", "health": [20.0, 13.4]}]


def test_equal_health_at_time_out_is_a_draw_round(models):
    rules = _rules(round_seconds=1.0, rounds=2, wins_needed=2, end_seconds=0.2)
    s = run(ScriptInput({"duration": 10.0}), models, fighters=2, rules=rules)
    m = s["match"]
    assert [r["how"] for r in m["rounds"]] == ["time", "time"] and all(r["winner"] == 0 for r in m["rounds"])
    assert m["winner"] == 0 and m["result"].startswith("draw match 0-0")


def test_hitstop_holds_both_fighters_and_presentation_only_slowmo(models, tmp_path):
    out = tmp_path / "h.jsonl"
    run(ScriptInput(ONE_HIT), models, fighters=2, rules=_rules(health=5.0), out=out)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    hit = next(r["frame"] for r in rows if any(e["type"] == "hit" for e in r["events"]))
    held = rows[hit + 1 : hit + 1 + Rules().hitstop_frames]
    assert all(r["match"]["hitstop"] < Rules().hitstop_frames for r in held)
    assert all(r["fighters"] == rows[hit]["fighters"] for r in held)  # the same poses, frame after frame
    assert rows[hit + 1 + Rules().hitstop_frames]["fighters"] != rows[hit]["fighters"]
    state = new_match(Rules())
    assert time_scale(state, Rules()) == 1.0
    ko = MatchState(**{**state.__dict__, "phase": "ko", "phase_frame": 0})
    assert time_scale(ko, Rules()) == Rules().ko_slowmo


def test_banners():
    r = Rules()
    s = new_match(r)
    assert banner(s, r) == "ROUND 1"
    assert banner(MatchState(**{**s.__dict__, "phase_frame": 40}), r) == "FIGHT"
    assert banner(MatchState(**{**s.__dict__, "phase": "over", "winner": 2}), r, ("ANA", "BO")) == "BO WINS"


def test_replay_reproduces_the_match_bit_for_bit(models, tmp_path):
    """Fighter 2 is the AI: the replay holds its commands as plain input and still gives the same motion hash."""
    script = {**ONE_HIT, "fighter2": [{"at": 0.0, "ai": True}]}
    rules = _rules(health=30.0, round_seconds=5.0)
    first = run(ScriptInput(script), models, rules=rules, replay=tmp_path / "replay.toml", seed=3)
    replay = ScriptInput(tmp_path / "replay.toml")
    assert replay.seed == 3  # the run's seed travels with the replay (fightdemo run uses it unless --seed is given)
    again = run(replay, models, rules=rules, seed=replay.seed)
    assert "ai = true" not in (tmp_path / "replay.toml").read_text()
    assert again["motion_sha256"] == first["motion_sha256"] and again["match"] == first["match"]
    assert again["frames"] == first["frames"]
    plain = run(ScriptInput(script), models, replay=tmp_path / "plain.toml", frames=90)
    assert run(ScriptInput(tmp_path / "plain.toml"), models)["motion_sha256"] == plain["motion_sha256"]


def test_match_runs_are_deterministic(models):
    a = run(ScriptInput(ONE_HIT), models, fighters=2, rules=_rules(health=5.0))
    b = run(ScriptInput(ONE_HIT), models, fighters=2, rules=_rules(health=5.0))
    assert a["motion_sha256"] == b["motion_sha256"] and np.isfinite(a["step_ms_median"])


def test_input_buffer_keeps_the_presses_of_hitstop_frames():
    assert down_buttons(Command(punch=True, sprint=True, pause=True)) == ("punch",)  # edge-launched inputs only
    assert down_buttons(Command(punch=True, ai=True)) == () == down_buttons(Command(punch=True, connected=False))
    q = buffer_presses((), (), ("punch",), frame=10, window=6)
    assert q == (("punch", 10),)
    assert buffer_presses(q, ("punch",), ("punch",), 11, 6) == q  # held on: still one press
    q = buffer_presses(q, ("punch",), ("kick",), 12, 6)
    assert q == (("punch", 10), ("kick", 12))  # released punch stays buffered
    assert buffer_presses(q, ("kick",), ("punch", "kick"), 13, 6) == (("kick", 12), ("punch", 13))  # the newest
    assert buffer_presses(q, (), (), 17, 6) == (("kick", 12),)  # punch is 7 frames old: dropped
    assert buffer_presses((), (), ("punch",), 10, 0) == ()  # input_buffer_frames = 0: no buffer
    merged = with_presses(Command(move=(0.0, 1.0)), ("kick",))
    assert merged.kick and merged.move == (0.0, 1.0) and pressed(Command(), merged).names() == {"kick"}


def _buffer_run(models, tap, window, out=None, replay=None):
    """Fighter 1 walks in and punches (its punch launched at frame 147 hits at 156); ``tap``: a kick pressed for
    one frame. Returns the run's summary and its rows."""
    f1 = [{"at": 0.0, "move": [0.0, 0.6]}, {"at": 1.2, "move": [0.0, 0.0]}]
    f1 += [{"at": 1.3 + 0.6 * i, "press": "punch"} for i in range(7)]
    f1 += [{"frame": tap, "press": "kick"}] if tap is not None else []
    rules = rules_from_dict({"match": SHORT, "feel": {"input_buffer_frames": window}})
    s = run(ScriptInput({"duration": 5.5, "fighter1": f1}), models, fighters=2, rules=rules, out=out, replay=replay)
    return s, [json.loads(line) for line in out.read_text().splitlines()] if out else []


def _kicks(rows):
    return [r["frame"] for r in rows for e in r["events"] if e["type"] == "launch" and e["kind"] == "kick"]


def test_a_tap_during_hitstop_launches_on_the_first_running_frame(models, tmp_path):
    out = tmp_path / "m.jsonl"
    _, rows = _buffer_run(models, None, 6, out)
    hit = next(r["frame"] for r in rows if any(e["type"] == "hit" for e in r["events"]))
    resume = hit + 1 + Rules().hitstop_frames  # the first frame the step runs again
    assert [r["frame"] for r in rows if r["match"]["hitstop"] == 0 and hit < r["frame"] < resume] == [resume - 1]
    first, rows = _buffer_run(models, hit + 2, 6, out, replay=tmp_path / "r.toml")
    assert _kicks(rows) == [resume]  # held frames drop the command; the buffer lands it
    again = run(ScriptInput(tmp_path / "r.toml"), models, fighters=2, rules=rules_from_dict({"match": SHORT}))
    assert again["motion_sha256"] == first["motion_sha256"]  # the replay (merged press included) is the same match
    assert _kicks(_buffer_run(models, hit + 2, 0, out)[1]) == []  # input_buffer_frames = 0: the tap is lost
    assert _kicks(_buffer_run(models, resume - 4, 2, out)[1]) == []  # 4 frames old at resume: beyond the window
    assert _kicks(_buffer_run(models, resume - 2, 2, out)[1]) == [resume]


def test_a_buffered_press_is_an_edge_even_if_the_button_was_held_before_hitstop(models):
    """Held into hit-stop, released and pressed again during it: the step still sees the button go down."""
    from fightdemo.game.fighter import start_fighters
    from fightdemo.game.match import _apply_buffer

    fighters = start_fighters(models, 2, 0)
    fighters[0] = replace(fighters[0], command=Command(kick=True, move=(0.0, 1.0)))
    state = replace(new_match(Rules()), frame=20, buffered=((("kick", 17),), (("punch", 10),)))
    fs, cmds = _apply_buffer(state, fighters, [Command(), Command()], window=6)
    assert pressed(fs[0].command, cmds[0]).names() == {"kick"} and fs[0].command.move == (0.0, 1.0)
    assert cmds[1] == Command() and fs[1] is fighters[1]  # fighter 2's press is 10 frames old: dropped
