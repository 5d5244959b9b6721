"""Match snapshots: a round trip replays the same motion, the bytes are the checksum, bad bytes are refused; the
sync test passes on the shipped game and catches a step that is not a function of the snapshot."""

import hashlib
import json
import struct
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fightdemo import resources
from fightdemo.game import match as mt
from fightdemo.game import rollback
from fightdemo.game.models import load_models
from fightdemo.game.rollback import advance, new_game, sync_test
from fightdemo.game.rules import load_rules
from fightdemo.game.snapshot import (
    MAGIC,
    GameState,
    SnapshotError,
    checksum,
    first_difference,
    load_state,
    save_state,
    snapshot_info,
)
from fightdemo.input.command import Command
from fightdemo.input.script import ScriptInput


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


@pytest.fixture(scope="module")
def rules():
    return load_rules()


@pytest.fixture(scope="module")
def commands():
    script = ScriptInput(resources.script_path("showcase"))
    return [[script.command(k + 1, f) for k in range(2)] for f in range(script.frames)]


def _play(state: GameState, commands, models, a: int, b: int) -> tuple[GameState, str]:
    h = hashlib.sha256()
    for f in range(a, b):
        state, _, _ = advance(state, commands[f], models)
        for x in state.fighters:
            h.update(x.character.positions.tobytes())
    return state, h.hexdigest()


@pytest.fixture(scope="module")
def midgame(models, rules, commands):
    """The showcase match at frame 150 (strikes, avoidances and hit reactions are under way by then)."""
    state, _ = _play(new_game(models, rules), commands, models, 0, 150)
    return state


def test_round_trip_plays_the_same_motion(models, commands, midgame):
    blob = save_state(midgame, models_id="m1")
    back = load_state(blob, models_id="m1")
    assert save_state(back, models_id="m1") == blob  # deterministic bytes: they are the state's checksum
    end_a, a = _play(midgame, commands, models, 150, 230)
    end_b, b = _play(back, commands, models, 150, 230)
    _, c = _play(load_state(blob), commands, models, 150, 230)  # a second load: the first run changed nothing in it
    assert a == b == c
    assert checksum(save_state(end_a)) == checksum(save_state(end_b))
    assert checksum(save_state(end_a)) != checksum(blob)
    assert snapshot_info(blob)["models"] == "m1" and 20_000 < len(blob) < 400_000


def test_snapshot_holds_every_part_of_the_match(midgame):
    back = load_state(save_state(midgame))
    assert back.match == midgame.match and back.rules == midgame.rules
    for f, g in zip(midgame.fighters, back.fighters, strict=True):
        assert f.rng.bit_generator.state == g.rng.bit_generator.state and f.rng is not g.rng
        assert f.ai_rng.random() == g.ai_rng.random()  # the streams go on alike
        assert f.ai == g.ai and f.blend == g.blend and f.idle == g.idle and f.command == g.command
        assert f.attacks == g.attacks and f.avoid == g.avoid and f.reaction == g.reaction
        assert np.array_equal(f.character.history.keys, g.character.history.keys)
        assert np.array_equal(f.locomotion.phase_history, g.locomotion.phase_history)
        assert g.character.history._ring is None  # a cache, rebuilt on the next push


def test_first_difference_names_the_field(midgame):
    a = save_state(midgame)
    f1 = midgame.fighters[1]
    moved = replace(f1, character=replace(f1.character, root_pos=f1.character.root_pos + [0.0, 0.0, 0.01]))
    b = save_state(GameState(midgame.match, [midgame.fighters[0], moved], midgame.rules))
    assert first_difference(a, a) is None
    d = first_difference(a, b)
    assert d.startswith("state.fighters[1].character.root_pos[2]: ")
    c = save_state(GameState(replace(midgame.match, timer=midgame.match.timer - 1), midgame.fighters, midgame.rules))
    assert first_difference(a, c).startswith("state.match.timer: ")


def _header(blob: bytes) -> tuple[dict, bytes]:
    size = struct.unpack_from("<I", blob, len(MAGIC) + 2)[0]
    start = len(MAGIC) + 6
    return json.loads(blob[start : start + size]), blob[start + size :]


def _rebuild(header: dict, rest: bytes, version: int = 1) -> bytes:
    h = json.dumps(header).encode()
    return MAGIC + struct.pack("<HI", version, len(h)) + h + rest


def test_bad_snapshots_are_refused_with_the_reason(midgame):
    blob = save_state(midgame, models_id="m1")
    header, rest = _header(blob)
    with pytest.raises(SnapshotError, match="magic"):
        load_state(b"PK\x03\x04" + blob)
    with pytest.raises(SnapshotError, match="truncated"):
        load_state(blob[:-100])
    with pytest.raises(SnapshotError, match="version 9"):
        load_state(_rebuild(header, rest, version=9))
    with pytest.raises(SnapshotError, match="models 'm1', these are 'm2'"):
        load_state(blob, models_id="m2")
    forged = json.loads(json.dumps(header))
    forged["state"]["o"] = "os:system"
    with pytest.raises(SnapshotError, match="not a fightdemo class"):
        load_state(_rebuild(forged, rest))
    drift = json.loads(json.dumps(header))
    del drift["state"]["v"]["fighters"]["l"][0]["v"]["since_hit"]
    with pytest.raises(SnapshotError, match=r"fighters\[0\]: Fighter fields differ from this code's \(since_hit\)"):
        load_state(_rebuild(drift, rest))
    with pytest.raises(TypeError, match="not part of a snapshot"):
        save_state(GameState(midgame.match, [object()], None))


@given(st.integers(0, 10**9), st.binary(min_size=1, max_size=8))
def test_mutated_snapshots_load_or_are_refused(midgame_blob, seed, junk):
    """Any byte mutation either loads (array bytes) or raises SnapshotError, never another exception."""
    rng = np.random.default_rng(seed)
    data = bytearray(midgame_blob)
    at = int(rng.integers(0, len(data)))
    data[at : at + len(junk)] = junk
    try:
        load_state(bytes(data))
    except SnapshotError:
        pass


@pytest.fixture(scope="module")
def midgame_blob(midgame):
    return save_state(midgame)


def _ai(k: int, f: int) -> Command:
    return Command(ai=True)


def test_sync_test_passes_on_the_game(models, rules):
    r = sync_test(_ai, models, rules, 45, window=3)
    assert r.ok and r.rollbacks == 43 and r.resimulated == 43 * 3, r.line()
    assert "0 mismatches" in r.line()


def test_sync_test_catches_state_outside_the_snapshot(models, rules, monkeypatch):
    """A step that reads a counter the snapshot does not hold (hidden state) differs on re-simulation."""
    calls = {"n": 0}
    real = mt.match_step

    def leaky(state, fighters, *a, **k):
        calls["n"] += 1
        m, fs, info, stepped = real(state, fighters, *a, **k)
        if calls["n"] == 30:  # the 30th call is a re-simulation of an earlier frame
            f = fs[0]
            fs = [replace(f, since_hit=f.since_hit + 1), fs[1]]
        return m, fs, info, stepped

    monkeypatch.setattr(rollback.mt, "match_step", leaky)
    r = sync_test(_ai, models, rules, 40, window=2)
    assert not r.ok and r.mismatch_frame is not None
    assert r.difference.startswith("state.fighters[0].since_hit: ")
    assert "MISMATCH at frame" in r.line()


def test_cli_sync_test():
    out = subprocess.run(
        [sys.executable, "-m", "fightdemo.cli", "run", "--script", "showcase", "--sync-test", "2", "--frames", "30"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "sync test: 30 frames, rolled back 2 frames 29 times" in out.stdout and "0 mismatches" in out.stdout


def test_a_moves_file_path_is_not_part_of_the_state(midgame):
    """Where a designer's move was defined (shown relative to the working folder) must not change the checksum."""
    from fightdemo.control.attacks import Attack, Strike

    def with_origin(origin: str) -> bytes:
        f = midgame.fighters[0]
        s = Strike(3, 0, 5, 9, "arm_r", "punch", 4.0, "jab", "punch", origin)
        return save_state(
            GameState(midgame.match, [replace(f, attacks={"punch": Attack(s, 2)}), *midgame.fighters[1:]])
        )

    a, b = with_origin("assets/moves.toml:18"), with_origin("/elsewhere/assets/moves.toml:18")
    assert a == b and b"moves.toml" not in a
    assert load_state(a).fighters[0].attacks["punch"].strike.origin == "auto"


def test_a_capture_keeps_its_random_streams_and_shares_the_rest(midgame):
    from fightdemo.game.snapshot import capture

    c = capture(midgame)
    f, g = midgame.fighters[0], c.fighters[0]
    assert g.rng is not f.rng and g.rng.bit_generator.state == f.rng.bit_generator.state
    assert g.character is f.character and c.match is midgame.match  # immutable by convention: shared, not copied
    f_before = f.rng.bit_generator.state
    g.rng.random()  # drawing from the capture leaves the original's stream where it was
    assert f.rng.bit_generator.state == f_before and save_state(capture(c)) != save_state(midgame)


def test_sync_test_catches_a_step_that_changes_old_state_in_place(models, rules, monkeypatch):
    """In-memory captures share arrays with later states; a step writing into an old array breaks them, and the sync
    test (half its restores from captures) says where."""
    calls = {"n": 0}
    real = mt.match_step

    def in_place(state, fighters, *a, **k):
        calls["n"] += 1
        if calls["n"] == 25:
            fighters[1].character.root_pos[0] += 1e-6  # the state before this frame, which captures share
        return real(state, fighters, *a, **k)

    monkeypatch.setattr(rollback.mt, "match_step", in_place)
    r = sync_test(_ai, models, rules, 40, window=2)
    assert not r.ok and r.difference.startswith("state.fighters["), r.line()
