"""Synthesised fighter pairs: outcomes of kinematic replays, mirrored copies, held-out strikes, the targeting
dataset, the redirected space, and ``fightdemo data pairs``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fightdemo.cli import main
from fightdemo.game.pairs import synthesise
from fightdemo.game.pairspace import carry, redirected_space, relative
from fightdemo.layout import NETWORKS, TARGETING_INPUT
from fightdemo.nets.data import open_dataset
from tests.synthetic_pairs import pairs_library


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    root = tmp_path_factory.mktemp("pairs")
    lib = pairs_library(root / "lib")
    summary = synthesise(lib, root / "out", count=24, seed=5, hold_out=0.5, progress=False)
    return root / "out", summary


def test_pairs_record_outcomes_mirrored_and_hold_strikes_out(made):
    out, summary = made
    doc = json.loads((out / "pairs.json").read_text())
    pairs = doc["pairs"]
    assert len(pairs) == 48 and summary["pairs"] == 48
    originals, mirrors = pairs[0::2], pairs[1::2]
    for a, b in zip(originals, mirrors, strict=True):  # a reflected world: the same outcome, the bearing negated
        assert not a["mirrored"] and b["mirrored"] and a["landed"] == b["landed"]
        assert b["bearing"] == pytest.approx(-a["bearing"]) and b["margin"] == pytest.approx(a["margin"], abs=1e-6)
    assert summary["held_out_strikes"] == {"punch": 1} and len(doc["held_out"]) == 1
    used = {p["strike"] for p in pairs}
    assert len(used) == 1  # two strikes in the library, one held out
    stand = [p for p in pairs if not p["avoid"]]
    dodge = [p for p in pairs if p["avoid"]]
    assert any(p["landed"] for p in stand)
    assert np.mean([p["landed"] for p in dodge]) < np.mean([p["landed"] for p in stand])
    for p in pairs:
        assert (p["margin"] < 0) == p["landed"] and (p["region"] != "") == p["landed"]


def test_datasets_open_for_their_networks(made):
    out, summary = made
    data = open_dataset(out / "targeting", "targeting")
    assert len(data.X) == summary["rows"]["targeting"] > 0 and np.isfinite(data.X).all() and np.isfinite(data.Y).all()
    assert data.X.shape[1] == NETWORKS["targeting"].input.size
    assert not (out / "avoidance").exists()  # the avoidance network's rows are searched: fightdemo data escapes
    t = open_dataset(out / "targeting")
    opp = TARGETING_INPUT.get(np.asarray(t.X), "opponent_root")
    assert (np.hypot(opp[:, 0], opp[:, 1]) < 2.5).all()
    # targets are corrections to the clip's series carried rigidly into T_B^A: none where the opponent stands where
    # the strike landed (each pair's first copy), some where it was moved round (the other copies)
    for g in t.clips:
        n = g["rows"] // 3
        y = np.abs(np.asarray(t.Y[g["start"] : g["start"] + g["rows"]]))
        assert y[:n].max() < 1e-4 and y[n:].max() > 1e-2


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
    origin, t_yaw = redirected_space(np.array([1.0, 0.5, 1.0]), np.array([2.0, 0.0, 1.0]))
    assert np.allclose(origin, [1.0, 0.0, 1.0]) and t_yaw == pytest.approx(np.pi / 2)


def test_pairs_command(tmp_path, capsys):
    lib = pairs_library(tmp_path / "lib")
    assert main(["data", "pairs", "--clips", str(lib), "--out", str(tmp_path / "o"), "--pairs", "6", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "punch/stand" in text and "held-out strikes" in text and "rows: targeting" in text
    assert main(["data", "pairs", "--clips", str(tmp_path / "nothing"), "--out", str(tmp_path / "o2")]) == 2
    assert "not a clip library" in capsys.readouterr().err
