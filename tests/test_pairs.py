"""The shared parts of the searches' material: held-out strikes and moving series between spaces."""

from __future__ import annotations

import numpy as np

from fightdemo.control.attacks import Strike
from fightdemo.game.pairs import held_out, strike_id
from fightdemo.game.pairspace import carry, relative


def _strikes(kind: str, n: int) -> list[Strike]:
    return [Strike(i, 10, 20, 30, "Hand_R", kind, 1.0, f"{kind}{i}") for i in range(n)]


def test_held_out_takes_a_seeded_share_of_each_kind():
    strikes = _strikes("punch", 10) + _strikes("kick", 5) + _strikes("signature", 1)
    held = held_out(strikes, 0.2, 0)
    kinds = [s.kind for s in strikes if strike_id(s) in held]
    assert kinds.count("punch") == 2 and kinds.count("kick") == 1 and "signature" not in kinds  # one alone stays
    assert held == held_out(list(reversed(strikes)), 0.2, 0)  # a set of ids, not of positions
    assert held != held_out(strikes, 0.2, 1) and held_out(strikes, 0.0, 0) == set()


def test_carry_moves_series_between_spaces_and_back():
    rng = np.random.default_rng(0)
    root, keys = rng.normal(size=(3, 7, 8)), rng.normal(size=(3, 7, 11, 12))
    yaw, off = rng.normal(size=3), rng.normal(size=(3, 3)) * np.array([1.0, 0.0, 1.0])
    r2, k2 = carry(root, keys, yaw, off)
    back_yaw, back_off = relative(np.zeros((3, 3)), np.zeros(3), off, yaw)  # the inverse transform
    r3, k3 = carry(r2, k2, back_yaw, back_off)
    assert np.allclose(r3, root) and np.allclose(k3, keys)
    one = np.zeros((1, 7, 11, 12))
    one[..., 2] = 1.0  # a key joint 1 m ahead
    _, moved = carry(np.zeros((1, 7, 8)), one, np.array([np.pi / 2]), np.array([[1.0, 0.0, 0.0]]))
    assert np.allclose(moved[0, 0, 0, :3], [2.0, 0.0, 0.0])
