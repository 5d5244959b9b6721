"""Fuzzing the designer's match files: ``assets/rules.toml`` and ``assets/moves.toml``. Any bytes (and any value of
any type in any field) give valid rules / moves or the reader's own error naming the file."""

from __future__ import annotations

import math
import tomllib

import pytest
from hypothesis import HealthCheck, example, given, settings

from fightdemo import resources
from fightdemo.control.clipdb import load_clipdb
from fightdemo.control.moves import MovesError, load_moves, moves_from_dict
from fightdemo.game.rules import Rules, RulesError, load_rules, rules_from_dict
from tests.fuzzing import examples, field_mutated, mutated, parse_or_refuse

pytestmark = pytest.mark.fuzz

RULES = (resources.data_dir("assets") / "rules.toml").read_bytes()
MOVES = (resources.data_dir("assets") / "moves.toml").read_bytes()
RULES_DOC = tomllib.loads(RULES.decode())
MOVES_DOC = tomllib.loads(MOVES.decode())
CLIPS = load_clipdb(resources.models_dir() / "clips.npz")


def check_rules(r: Rules) -> None:
    assert r.health > 0 and 1 <= r.wins_needed <= r.rounds
    assert all(math.isfinite(v) for v in (r.round_seconds, r.reference_speed, r.min_scale, r.max_scale))
    assert r.min_scale <= r.max_scale


def check_moves(result) -> None:
    db, strikes = result
    for s in strikes:
        assert 0 <= s.clip < len(db.clips)
        assert s.kind in ("punch", "kick", "signature")


@settings(max_examples=examples(150))
@given(mutated([RULES], max_mutations=4))
@example(b"\xff\xfe")
@example(b"[match]\nhealth = " + b"9" * 5000)
def test_rules_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz_rules.toml"
    path.write_bytes(data)
    r = parse_or_refuse(lambda: load_rules(path), RulesError, str(path), len(data))
    if r is not None:
        check_rules(r)


@settings(max_examples=examples(150))
@given(field_mutated(RULES_DOC, max_mutations=3))
@example({"match": {"health": 10**400}})
@example({"match": {"rounds": 2**70, "wins_needed": 2}})
@example({"damage": {"min_scale": float("nan")}})
def test_rules_any_values(doc):
    r = parse_or_refuse(lambda: rules_from_dict(doc, "fuzz_rules.toml"), RulesError, "fuzz_rules.toml", 4096)
    if r is not None:
        check_rules(r)


@settings(max_examples=examples(100), suppress_health_check=[HealthCheck.too_slow])
@given(mutated([MOVES], max_mutations=4))
@example(b"\xff\xfe")
@example(b'[[move]]\nclip = "Counter_Atk05"\nframes = [' + b"9" * 5000 + b', 2]\nbutton = "A"\n')
def test_moves_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz_moves.toml"
    path.write_bytes(data)
    r = parse_or_refuse(lambda: load_moves(path, CLIPS), MovesError, "fuzz_moves.toml", len(data) + 8 << 20)
    if r is not None:
        check_moves(r)


@settings(max_examples=examples(100), suppress_health_check=[HealthCheck.too_slow])
@given(field_mutated(MOVES_DOC, max_mutations=3))
@example({"move": [{"clip": "Counter_Atk05", "frames": [10**400, 2], "button": "A"}]})
@example({"move": [{"clip": "Counter_Atk05", "frames": [float("nan"), 2], "button": "A"}]})
@example({"move": [{"bvh": "/dev/zero", "button": "A"}]})
@example({"move": [{"library": "/nonexistent", "clip": "x", "button": "A"}]})
def test_moves_any_values(doc):
    r = parse_or_refuse(lambda: moves_from_dict(doc, "fuzz_moves.toml", CLIPS), MovesError, "fuzz_moves.toml", 8 << 20)
    if r is not None:
        check_moves(r)
