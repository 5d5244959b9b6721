"""The learned avoidance's escapes: the candidate slots of a clip database, the search that labels each situation
with every escape's score and the single best one, ``fightdemo data escapes``, and training the avoidance network
on the scores."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from fightdemo.cli import main
from fightdemo.control.clipdb import STEP_LABEL, add_steps, build_clipdb
from fightdemo.game.escape_search import BLOCK_MARGIN, score_rows, synthesise_escapes, tracked
from fightdemo.game.escapes import Escape, EscapeError, escape_candidates, escape_plays
from fightdemo.game.targeting import MAX_REACH, MAX_SWING
from fightdemo.layout import AVOIDANCE_OUTPUT, ESCAPE_FLOOR, ESCAPE_SLOTS, NETWORKS
from fightdemo.nets.data import open_dataset
from tests.synthetic_pairs import escapes_library


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return escapes_library(tmp_path_factory.mktemp("escapes") / "lib")


@pytest.fixture(scope="module")
def db(lib):
    d, added = add_steps(build_clipdb(lib), lib, {"WalkLeft02": 40})
    assert added == ["WalkLeft02"] and d.clips[-1]["label"] == STEP_LABEL and d.clips[-1]["frames"] == 40
    return d


@pytest.fixture(scope="module")
def searched(lib, db, tmp_path_factory):
    out = tmp_path_factory.mktemp("esc_out")
    return out, synthesise_escapes(lib, db, out, per_strike=3, seed=2, jobs_n=1, progress=False)


def test_candidates_are_every_offset_of_the_dodge_block_and_step_clips(db):
    escapes = escape_candidates(db, offset_step=6)
    names = [e.clip for e in escapes]
    assert set(names) == {"Dodge_Backward", "Shield_BlockStill", "WalkLeft02"}  # not the punch or the idle
    assert all(e.kind == ("block" if e.clip == "Shield_BlockStill" else "dodge") for e in escapes)
    dodge = [e for e in escapes if e.clip == "Dodge_Backward"]
    assert [e.frame for e in dodge] == list(range(0, 61 - 24, 6)) and all(e.end <= 61 for e in dodge)
    plays = escape_plays(db, escapes, "here.json")
    assert [db.clips[p.clip]["name"] for p in plays] == names and plays[0].kind == escapes[0].kind
    with pytest.raises(EscapeError, match="here.json: escape clip 'Nope'"):
        escape_plays(db, [Escape("Nope", 0, 10, "dodge")], "here.json")
    with pytest.raises(EscapeError, match="ends past"):
        escape_plays(db, [Escape("WalkLeft02", 30, 50, "dodge")], "here.json")


def test_more_escapes_than_slots_is_an_error_naming_the_offset_step(db, monkeypatch):
    import fightdemo.game.escapes as mod

    monkeypatch.setattr(mod, "ESCAPE_SLOTS", 4)
    with pytest.raises(EscapeError, match="more than the avoidance network's 4 slots.*offset step than 6"):
        escape_candidates(db)


def test_the_search_labels_each_situation_with_its_best_escape(searched, db):
    out, s = searched
    data = open_dataset(out / "avoidance", "avoidance")
    y = np.asarray(data.Y)
    labels = np.load(out / "avoidance" / "labels.npy")
    scores = np.load(out / "avoidance" / "scores.npy").astype(np.float32)
    assert len(y) == len(labels) == len(scores) == s["rows"] > 0 and y.shape[1] == ESCAPE_SLOTS
    assert np.array_equal(y, score_rows(np.load(out / "avoidance" / "scores.npy")))  # the targets: every score
    assert (y[:, len(s["escapes"]) :] == ESCAPE_FLOOR).all()
    assert (y[np.arange(len(y)), labels] >= y.max(1) - 1e-3).all()  # the label is a best score (float16 ties)
    assert (scores[np.arange(len(labels)), labels] >= scores.max(1) - 1e-3).all()  # the best (float16 stored)
    escapes = [Escape.from_json(v) for v in s["escapes"]]
    assert escapes == escape_candidates(db)
    best = scores[np.arange(len(labels)), labels]
    escaped = best >= 0.5  # an escape scores 1 + its margin - its costs (each well under 0.5), a touch its clearance
    assert sum(s["best_kind"].values()) == len(labels) and s["best_kind"].get("none", 0) == int((~escaped).sum())
    # the synthetic rest pose holds its arms out: the standing "block" catches the punch on them, a blocked strike
    for k, b in zip(labels, best, strict=True):
        if escapes[k].clip == "Shield_BlockStill":
            assert b == pytest.approx(1.0 + BLOCK_MARGIN, abs=1e-3)
    doc = json.loads((out / "escapes.json").read_text())
    assert len(doc["held_out"]) == s["held_out_strikes"] and doc["summary"]["rows"] == s["rows"]
    assert json.loads((out / "avoidance" / "meta.json").read_text())["summary"]["escape_search"]["escapes"]


def test_the_strike_follows_the_defender_until_its_aim_commits():
    caps = np.zeros((2, 1, 2, 3), np.float32)
    caps[..., 2] = 1.0  # the limb 1 m ahead of the attacker, where the defender stands
    at = np.array([0.0, 0.0, 1.0])
    moved = np.array([[0.0, 0.0, 1.3], [0.0, 0.0, 3.0], [1.0, 0.0, 1.0], [-5.0, 0.0, 0.1]])
    out = tracked(caps, at, moved)
    assert out.shape == (4, 2, 1, 2, 3)
    assert out[0, ..., 2] == pytest.approx(1.3) and out[1, ..., 2] == pytest.approx(1.0 + MAX_REACH)
    assert np.arctan2(out[2, 0, 0, 0, 0], out[2, 0, 0, 0, 2]) == pytest.approx(np.pi / 4)  # swung towards it
    assert np.arctan2(out[3, 0, 0, 0, 0], out[3, 0, 0, 0, 2]) == pytest.approx(-MAX_SWING)  # bounded


def test_the_search_does_not_depend_on_the_workers(lib, db, searched, tmp_path):
    out, _ = searched
    synthesise_escapes(lib, db, tmp_path, per_strike=3, seed=2, jobs_n=2, progress=False)
    for name in ("X.npy", "Y.npy", "scores.npy"):
        assert np.array_equal(np.load(out / "avoidance" / name), np.load(tmp_path / "avoidance" / name))


def test_escapes_command(lib, tmp_path, capsys):
    from fightdemo.control.clipdb import save_clipdb

    models = tmp_path / "models"
    save_clipdb(build_clipdb(lib), models / "clips.npz")
    assert main(["data", "clipdb", "--clips", str(lib), "--add-steps-to", str(models / "clips.npz")]) == 0
    assert "1 step cuts added (WalkLeft02)" in capsys.readouterr().out
    args = ["data", "escapes", "--clips", str(lib), "--out", str(tmp_path / "o"), "--models", str(models)]
    assert main([*args, "--rigid", "--per-strike", "1", "--jobs", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "situations of 1 strikes" in text and "best escape:" in text and re.search(r"delay \+0: \d+%", text)
    assert main(["data", "escapes", "--rigid", "--clips", str(tmp_path / "none"), "--out", str(tmp_path / "o2")]) == 2


def test_the_avoidance_network_trains_on_the_scores_and_exports_its_escapes(searched, tmp_path):
    from tests.synthetic_pairs import train_tiny

    out, s = searched
    r, net = train_tiny(out / "avoidance", tmp_path, "avoidance", epochs=8, batch=16)
    losses = [h["train_loss"] for h in r["history"]]
    assert np.isfinite(losses).all() and min(losses[1:]) < losses[0]
    assert net.meta["training"]["data_summary"]["escape_search"]["escapes"] == s["escapes"]
    x = np.asarray(open_dataset(out / "avoidance").X[:8])
    scores = AVOIDANCE_OUTPUT.get(net.run(x)[0], "escape")
    assert scores.shape == (8, ESCAPE_SLOTS) and np.isfinite(scores).all()


@pytest.fixture(scope="module")
def game():
    from dataclasses import replace

    from fightdemo.game.models import load_models

    m = load_models(threads=1)
    return replace(m, escapes=escape_plays(m.clips, escape_candidates(m.clips), "clips.npz"))


def test_escapes_played_in_the_game_go_through_the_runtime_path(game):
    from fightdemo.game.escape_duels import Placement, closed_loop_score, play_escapes, standing_run

    strike = next(s for s in game.strikes if s.kind == "punch")
    spots = [Placement(0.8, 0.0, 0.0), Placement(3.0, 0.0, 0.0)]
    hit_at, states = standing_run(game, strike, spots, (0, 2))
    assert hit_at[0] is not None and hit_at[1] is None  # in reach it lands on a defender who stands; 3 m away not
    assert set(states) == {0, 2} and len(states[2]) == 2
    escapes = escape_candidates(game.clips)
    slots = [0, next(i for i, e in enumerate(escapes) if e.kind == "block"), len(escapes) - 1]
    x, outcomes = play_escapes(game, strike, states[2][0], slots)
    assert x.shape == (NETWORKS["avoidance"].input.size,) and np.isfinite(x).all()
    assert len(outcomes) == 3 and all(len(o) == 5 for o in outcomes)
    score = closed_loop_score(outcomes)
    for slot, (hit, blocked, clear, travel, skating), sc in zip(slots, outcomes, score, strict=True):
        assert (sc > 0.5) == (not hit) and travel >= 0 and skating >= 0 and (clear < 0 or not hit)
        assert not blocked or escapes[slot].kind == "block"  # only a block blocks
    again, outcomes2 = play_escapes(game, strike, states[2][0], slots)  # the copies leave the state as it was
    assert np.array_equal(x, again) and [o[0] for o in outcomes] == [o[0] for o in outcomes2]


def test_escapes_are_played_over_the_evaluations_window(game, monkeypatch):
    """Skating is scored from the press to the strike's end + SKATE_TAIL frames (where `eval modules` stops), while
    travel is taken at the end of the active frames."""
    from fightdemo.game import escape_duels as ED

    strike = next(s for s in game.strikes if s.kind == "punch")
    _, states = ED.standing_run(game, strike, [ED.Placement(0.8, 0.0, 0.0)], (2,))
    steps, step = [], ED.sim.step_groups
    monkeypatch.setattr(ED.sim, "step_groups", lambda *a, **k: steps.append(1) or step(*a, **k))
    _, long = ED.play_escapes(game, strike, states[2][0], [0])
    frame0 = states[2][0][0].attacks[strike.kind].frame
    assert len(steps) == strike.end - strike.start + ED.SKATE_TAIL - frame0
    monkeypatch.setattr(ED, "SKATE_TAIL", 0)
    steps.clear()
    _, short = ED.play_escapes(game, strike, states[2][0], [0])
    assert len(steps) == max(strike.peak + ED.ACTIVE[1], strike.end - 1) - strike.start - frame0 + 1
    assert long[0][3] == short[0][3]  # the same travel


def test_in_game_search_needs_the_move_sets_strikes_in_the_library(lib, tmp_path, capsys):
    args = ["data", "escapes", "--clips", str(lib), "--out", str(tmp_path / "o"), "--quiet"]
    assert main(args) == 2 and "no training strike of the move set is in" in capsys.readouterr().err


def test_rescore_weighs_the_stored_outcomes_again(tmp_path, capsys):
    import json

    from fightdemo.game.escape_duels import closed_loop_score

    # two situations x three escapes: (hit, blocked, clearance, travel, skating); NaN: not played
    outcomes = np.array(
        [
            [[0, 0, 0.3, 0.5, 10.0], [0, 0, 0.2, 0.4, 2.0], [1, 0, -0.1, 0.1, 1.0]],
            [[0, 1, 0.0, 0.0, 5.0], [np.nan] * 5, [1, 0, -0.2, 0.0, 0.0]],
        ],
        np.float32,
    )
    out = tmp_path / "esc"
    (out / "avoidance").mkdir(parents=True)
    np.savez_compressed(out / "avoidance" / "outcomes.npz", outcomes=outcomes, delays=np.array([0, 3], np.int16))
    kinds = ["block", "step", "dodge"]
    summary = {"escapes": [[f"clip{i}", 0, 36, k] for i, k in enumerate(kinds)], "score": {"skate_cost": 0.005}}
    (out / "escapes.json").write_text(json.dumps({"summary": summary, "held_out": []}))
    (out / "avoidance" / "meta.json").write_text(json.dumps({"summary": {"escape_search": summary}}))

    score = closed_loop_score(outcomes, skate_cost=0.005)
    assert score[0, 0] > score[0, 1] > score[0, 2] and np.isnan(score[1, 1])
    assert score[1, 0] == pytest.approx(1 + 0.1 - 0.005 * 5)  # a block counts as escaped with the block margin
    assert score[1, 2] == pytest.approx(-0.2)  # hit: the clearance below zero alone

    assert main(["data", "escapes", "--out", str(out), "--rescore", "--skate-cost", "0.02"]) == 0
    assert "best escape: 1 block, 1 step" in capsys.readouterr().out
    labels = np.load(out / "avoidance" / "labels.npy")
    assert labels.tolist() == [1, 0]  # the skating escape loses its lead at 0.02 per cm/s
    y = np.load(out / "avoidance" / "Y.npy")
    assert y.shape == (2, ESCAPE_SLOTS) and y[1, 1] == ESCAPE_FLOOR and y[0, 3:].max() == ESCAPE_FLOOR
    assert np.allclose(y[0, :3], closed_loop_score(outcomes[0], skate_cost=0.02), atol=1e-3)
    doc = json.loads((out / "escapes.json").read_text())
    assert doc["summary"]["score"]["skate_cost"] == 0.02 and doc["summary"]["best_escapes_per_delay"] == {
        "0": 1.0,
        "3": 1.0,
    }
    meta = json.loads((out / "avoidance" / "meta.json").read_text())
    assert meta["summary"]["escape_search"]["score"]["skate_cost"] == 0.02


def test_rescore_needs_stored_outcomes(tmp_path, capsys):
    assert main(["data", "escapes", "--out", str(tmp_path), "--rescore"]) == 2
    assert "no outcomes to rescore" in capsys.readouterr().err
    assert main(["data", "escapes", "--out", str(tmp_path)]) == 2
    assert "--clips is required" in capsys.readouterr().err
