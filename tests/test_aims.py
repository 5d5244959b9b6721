"""Learned targeting's aims: the slots round the opponent, each played in the game by the search, and the network
trained on their scores."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fightdemo.cli import main
from fightdemo.game import aims, targeting
from fightdemo.game.aim_search import CHANGE_COST, aim_score, play_aims
from fightdemo.game.escape_duels import Placement
from fightdemo.layout import NETWORKS, TARGETING_OUTPUT
from fightdemo.skeleton import CANONICAL
from tests.synthetic_pairs import pairs_library, train_tiny


def test_the_aims_name_the_output_slots_and_include_the_analytic_aim():
    assert [a.name for a in aims.AIMS] == list(TARGETING_OUTPUT.part("aim").fields) and len(aims.AIMS) == 36
    rng = np.random.default_rng(0)
    opp = rng.normal(size=(21, 3)) + np.array([0.0, 1.0, 1.0])
    vel = np.array([0.3, 0.0, -0.2])
    for height in (0.9, 1.3, 1.7):
        k = aims.analytic_slot(opp, height)
        a = aims.AIMS[k]
        assert a.depth == 0.0 and a.lateral == 0.0
        assert np.allclose(aims.aim_point(k, opp, vel, 5, np.zeros(3)), targeting.target_point(opp, vel, 5, height))
    head = np.zeros((21, 3))
    head[CANONICAL.index("Head")] = [0.0, 1.6, 1.0]  # straight ahead of an attacker at the origin
    deep = aims.AIMS.index(aims.AimSlot("Head", 0.4, 0.0))
    side = aims.AIMS.index(aims.AimSlot("Head", 0.0, 0.2))
    assert np.allclose(aims.aim_point(deep, head, np.zeros(3), 0, np.zeros(3)), [0.0, 1.6, 1.4])
    assert np.allclose(aims.aim_point(side, head, np.zeros(3), 0, np.zeros(3)), [-0.2, 1.6, 1.0])  # its right: -X


@pytest.fixture(scope="module")
def game():
    from fightdemo.game.models import load_models

    return load_models(threads=1)


def test_every_aim_is_played_through_the_runtime_path(game):
    strike = next(s for s in game.strikes if s.kind == "punch")
    slots = [0, 4, len(aims.AIMS) - 1]
    x, outcomes, analytic = play_aims(game, strike, Placement(0.9, 0.2, 0.0), slots, ((0.0, 0.0), (0.0, -0.6)))
    assert x.shape == (2, NETWORKS["targeting"].input.size) and np.isfinite(x).all()
    assert np.array_equal(x[0], x[1])  # walking from the launch: the launch's row is the standing one
    assert (
        outcomes.shape == (2, 3, 3) and set(outcomes[..., 0].ravel()) <= {0.0, 1.0} and (outcomes[..., 1:] >= 0).all()
    )
    assert np.array_equal(outcomes[0, :, 1], outcomes[1, :, 1])  # the change is the aim's, at the launch
    assert aims.AIMS[analytic].depth == 0.0 and aims.AIMS[analytic].lateral == 0.0
    far_x, far, _ = play_aims(game, strike, Placement(3.0, 0.0, 0.0), slots)
    assert far.shape == (1, 3, 3) and far[..., 0].sum() == 0 and not np.array_equal(far_x, x)  # 3 m: no aim lands
    score = aim_score(outcomes)  # the mean over the defender standing and walking
    both = outcomes[..., 0] - CHANGE_COST * outcomes[..., 1]
    assert score.shape == (3,) and np.allclose(score, both.mean(axis=0), atol=1e-6)
    again = play_aims(game, strike, Placement(0.9, 0.2, 0.0), slots, ((0.0, 0.0), (0.0, -0.6)))
    assert np.array_equal(again[0], x) and np.array_equal(again[1], outcomes)  # deterministic


def test_a_defender_who_walked_before_the_launch_is_its_own_situation(game):
    """With --prewalk the walking defender is moving when the strike launches, where the placement put it: its
    input row differs from the standing one's, and each walk is a training row scored by its own outcomes."""
    from fightdemo.game.aim_search import situations, walked_start

    strike = next(s for s in game.strikes if s.kind == "punch")
    at, stick = Placement(1.0, 0.1, 0.0), (0.6, 0.0)
    a, d = walked_start(game, strike, at, stick, 12)
    stand = walked_start(game, strike, at, (0.0, 0.0), 12)
    assert np.hypot(*d.character.history.root_vel[-1][[0, 2]]) > 0.2  # moving at the launch
    assert np.hypot(*(d.character.root_pos - stand[1].character.root_pos)[[0, 2]]) < 0.15  # near the placement
    assert strike.kind in a.attacks and a.engaged[strike.kind].frame == a.character.frame == 12
    slots = [0, 4]
    x, o, analytic = play_aims(game, strike, at, slots, ((0.0, 0.0), stick), prewalk=12)
    assert x.shape == (2, NETWORKS["targeting"].input.size) and not np.array_equal(x[0], x[1])
    rows = situations(x, o, analytic, 12)
    assert [r[3] for r in rows] == [False, True] and all(r[1].shape == (1, 2, 3) for r in rows)
    assert np.array_equal(rows[1][1][0], o[1]) and situations(x, o, analytic, 0)[0][1] is o


def test_defender_moves_stand_first_then_walk_in_seeded_directions():
    from fightdemo.game.aim_search import WALK, defender_moves

    moves = defender_moves(np.random.default_rng(3), 2)
    assert moves[0] == (0.0, 0.0) and len(moves) == 3
    assert all(np.hypot(*m) == pytest.approx(WALK) for m in moves[1:])
    assert moves == defender_moves(np.random.default_rng(3), 2) and defender_moves(np.random.default_rng(3), 0) == (
        (0.0, 0.0),
    )


def test_the_analytic_slot_played_learned_is_the_analytic_redirect(game):
    from fightdemo.evals.modules import choose, duel

    strike = next(s for s in game.strikes if s.kind == "kick")
    at = Placement(1.0, -0.3, 0.1)
    _, o, analytic = play_aims(game, strike, at, list(range(len(aims.AIMS))))
    hit, _, _ = duel(choose(game, "matching", "analytic"), strike, at, None)
    assert bool(o[0, analytic, 0]) == hit


def test_the_targeting_network_trains_on_aim_scores(game, tmp_path):
    from fightdemo.game.pairs import _Writer

    strike = next(s for s in game.strikes if s.kind == "punch")
    w = _Writer("targeting")
    for i, d in enumerate((0.7, 0.9, 1.1, 3.0)):
        x, o, _ = play_aims(game, strike, Placement(d, 0.1 * i, 0.0), [0, 4, 20])
        y = np.zeros((1, TARGETING_OUTPUT.size), np.float32)
        y[0, [0, 4, 20]] = aim_score(o)
        w.add(x, y, f"s{i}", strike.name, strike.kind, False)
    w.write(tmp_path / "targeting", {"aim_search": {"aims": [a.name for a in aims.AIMS]}})
    r, net = train_tiny(tmp_path / "targeting", tmp_path, "targeting", epochs=4, batch=2)
    assert np.isfinite([h["train_loss"] for h in r["history"]]).all()
    m = replace(game, targeting_net=net)
    from fightdemo.evals.modules import choose, duel

    hit, apos, _ = duel(choose(m, "matching", "learned"), strike, Placement(0.9, 0.0, 0.0), None)
    assert np.isfinite(apos).all()


def test_aims_command_needs_the_move_sets_strikes_in_the_library(tmp_path, capsys):
    lib = pairs_library(tmp_path / "lib")
    args = ["data", "aims", "--clips", str(lib), "--out", str(tmp_path / "o"), "--quiet"]
    assert main(args) == 2 and "no training strike of the move set is in" in capsys.readouterr().err


def _init(seen: list) -> None:
    seen.append("here")


def test_in_workers_keeps_the_jobs_order_with_and_without_a_pool():
    from fightdemo.game.escape_duels import in_workers

    seen: list = []
    with in_workers(abs, [-3, 1, -2], 1, _init, (seen,)) as results:
        assert list(results) == [3, 1, 2] and seen == ["here"]  # one worker: set up and run here
    with in_workers(abs, [-3, 1, -2, 5], 2, _init, ([],)) as results:
        assert list(results) == [3, 1, 2, 5]
