"""Fuzzing the TOML readers: input scripts and layers.toml. Any bytes (and any value of any type in any field)
give a valid script / config or the reader's own error naming the file and the place."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings

from fightdemo.app.layers_toml import same_config, to_toml
from fightdemo.input.script import MAX_SECONDS, ScriptError, ScriptInput
from fightdemo.layering import LayerConfigError, load_config, parse_config
from tests.fuzzing import examples, field_mutated, mutated, parse_or_refuse

pytestmark = pytest.mark.fuzz

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = [(ROOT / "assets/scripts" / n).read_bytes() for n in ("walk_punch.toml", "showcase.toml")]
LAYERS = (ROOT / "assets/layers.toml").read_bytes()
SCRIPT_DOC = tomllib.loads(SCRIPTS[1].decode())
LAYERS_DOC = tomllib.loads(LAYERS.decode())


def check_script(s: ScriptInput) -> None:
    assert 1 <= s.frames <= math.ceil(MAX_SECONDS * s.fps) + 1
    for f in (1, 2):
        for frame in {0, 1, s.frames // 2, s.frames - 1}:
            c = s.command(f, frame)
            assert all(-1.0 <= v <= 1.0 for v in (*c.move, *c.aim))


@settings(max_examples=examples(150))
@given(mutated(SCRIPTS, max_mutations=4))
@example(SCRIPTS[0].replace(b"at = 1.0", b"at = 1e308"))  # at x fps overflowed math.floor
@example(SCRIPTS[0].replace(b"duration = 7.0", b"duration = 7.0\nfps = 1e300"))
@example(b"\xff\xfe")
@example(b"duration = " + b"9" * 5000)  # tomllib's int() refuses over 4300 digits with a plain ValueError
def test_script_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz_script.toml"
    path.write_bytes(data)
    s = parse_or_refuse(lambda: ScriptInput(path), ScriptError, str(path), len(data))
    if s is not None:
        check_script(s)


@settings(max_examples=examples(150))
@given(field_mutated(SCRIPT_DOC, max_mutations=3))
@example({"fps": 1e300, "fighter1": [{"at": 1.0, "press": "punch"}]})
@example({"fighter1": [{"frame": 2**62, "press": "punch"}]})
@example({"duration": 10**400})
@example({"fighter1": [{"at": 0.0, "press": [["punch"]]}]})
def test_script_any_values(doc):
    s = parse_or_refuse(lambda: ScriptInput(doc, source="fuzz.toml"), ScriptError, "fuzz.toml", 4096)
    if s is not None:
        check_script(s)


def check_layers(cfg, size: int) -> None:
    for b in cfg.behaviours.values():
        assert b.priorities.shape == b.gains.shape == (12,)
        assert np.isfinite(b.gains).all() and not np.isnan(b.priorities).any()
        assert math.isfinite(b.blend_in) and b.blend_in >= 0 and math.isfinite(b.blend_out) and b.blend_out >= 0
    again = parse_config(tomllib.loads(to_toml(cfg, LAYERS.decode(errors="replace"))))  # saving keeps it
    assert same_config(again, cfg)


@settings(max_examples=examples(150))
@given(mutated([LAYERS], max_mutations=4))
@example(b"[idle]\npriority = { all = 0 }\n\xff")
@example(LAYERS.replace(b"blend_in = 6", b"blend_in = 1e400"))
@example(LAYERS.replace(b"blend_in = 6", b"blend_in = " + b"9" * 5000))
def test_layers_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz_layers.toml"
    path.write_bytes(data)
    cfg = parse_or_refuse(lambda: load_config(path), LayerConfigError, str(path), len(data))
    if cfg is not None:
        check_layers(cfg, len(data))


@settings(max_examples=examples(150))
@given(field_mutated(LAYERS_DOC, max_mutations=3))
@example({"idle": {"mode": ["override"]}})
@example({"idle": {"priority": {"all": 10**400}}})  # an int TOML reads and float() cannot take
@example({"defaults": {"blend_in": -(10**400)}})
def test_layers_any_values(doc):
    cfg = parse_or_refuse(lambda: parse_config(doc, "fuzz.toml"), LayerConfigError, "fuzz.toml", 4096)
    if cfg is not None:
        check_layers(cfg, 4096)
