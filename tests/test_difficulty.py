"""AI difficulty: the levels' reaction time, avoidance share and aggression, and the seeded match table's command."""

import numpy as np
import pytest

from fightdemo.game.ai import LEVELS, AIState, ai_command, ai_level

ME, NEAR = np.zeros(3), np.array([0.0, 0.0, 1.0])


def _avoid_rate(level: str, n: int = 400) -> float:
    rng = np.random.default_rng(0)
    st = AIState(level=LEVELS[level])
    return np.mean([ai_command(st, ME, NEAR, {"punch": i}, False, rng, now=i + 20)[0].avoid for i in range(n)])


def test_harder_levels_avoid_more_and_react_sooner():
    rates = [_avoid_rate(lv) for lv in ("easy", "normal", "hard")]
    assert rates[0] < rates[1] < rates[2]
    assert abs(rates[2] - LEVELS["hard"].avoid_chance) < 0.06
    easy = AIState(level=LEVELS["easy"])
    rng = np.random.default_rng(1)
    cmd, st = ai_command(easy, ME, NEAR, {"punch": 100}, False, rng, now=105)  # 5 frames after the launch: unseen
    assert not cmd.avoid and not st.watched
    _, st = ai_command(st, ME, NEAR, {"punch": 100}, False, rng, now=100 + LEVELS["easy"].reaction_frames)
    assert st.watched == frozenset({"punch@100"})


def test_harder_levels_attack_more_often():
    def attacks(level: str) -> int:
        st, rng, n = AIState(level=LEVELS[level]), np.random.default_rng(2), 0
        for i in range(900):
            cmd, st = ai_command(st, ME, NEAR, {}, False, rng, now=i)
            n += cmd.punch or cmd.kick
        return n

    assert attacks("easy") < attacks("normal") < attacks("hard")


def test_unknown_level_is_one_line():
    with pytest.raises(ValueError, match="unknown AI difficulty 'brutal' \\(choose from easy, normal, hard\\)"):
        ai_level("brutal")


def test_difficulty_table_command_rows(tmp_path):
    """The table's machinery on two short matches (the 20-match table is in docs/game.md, with its command)."""
    from fightdemo.evals.difficulty import difficulty_matches, format_difficulty
    from fightdemo.game.rules import rules_from_dict

    rules = rules_from_dict({"match": {"round_seconds": 2.0, "intro_seconds": 0.2, "end_seconds": 0.2}})
    rows = difficulty_matches(None, rules, "hard", "easy", matches=2, max_seconds=20.0)
    assert [(r["seed"], r["fighter1"], r["fighter2"]) for r in rows] == [(0, "hard", "easy"), (1, "easy", "hard")]
    assert all(r["winner"] in ("hard", "easy", "draw") for r in rows)  # 2 s rounds: the match ends in 20 s
    table = format_difficulty(rows, "hard", "easy")
    assert table.count("\n| ") == 3 and "hard won" in table  # the separator and two matches
