"""Rollback netplay: the wire format, rollback against the offline run, the handshake's refusals, a lost peer, a
desync caught by the checksums, fuzzed packets, and two peers as two processes through an emulated link."""

import heapq
import json
import subprocess
import sys
import time
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fightdemo import resources
from fightdemo.game.models import load_models
from fightdemo.game.rules import load_rules
from fightdemo.game.runner import run
from fightdemo.input.command import Command
from fightdemo.input.script import ScriptInput
from fightdemo.net import peer as peer_mod
from fightdemo.net import protocol as pr
from fightdemo.net.link import Emulation, Link, parse_address
from fightdemo.net.peer import Peer, Settings
from fightdemo.net.probe import differences, probe, probe_lines
from fightdemo.net.session import RollbackGame

FRAMES = 150  # 5 s of the showcase: the intro, walking in, the first strikes


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


@pytest.fixture(scope="module")
def rules():
    return load_rules()


@pytest.fixture(scope="module")
def script():
    return ScriptInput(resources.script_path("showcase"))


@pytest.fixture(scope="module")
def offline(models, rules):
    return run(ScriptInput(resources.script_path("showcase")), models, frames=FRAMES, rules=rules)


@pytest.fixture(scope="module")
def my_probe(models, rules):
    return probe(models, rules)


commands = st.builds(
    Command,
    move=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    aim=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    trigger_l=st.floats(0, 1),
    trigger_r=st.floats(0, 1),
    **{b: st.booleans() for b in ("punch", "kick", "signature", "avoid", "advanced_l", "advanced_r", "sprint", "ai")},
)


@given(st.lists(commands, max_size=pr.MAX_INPUTS), st.integers(0, 2**32 - 1))
def test_inputs_travel_exactly(cmds, frame):
    payload = pr.encode_inputs(pr.Inputs(3, frame, frame, tuple(cmds), 17, 5, 2))
    data = pr.pack(pr.INPUT, 7, 1, payload, b"k" * 32)
    got = pr.decode_inputs(pr.unpack(data, b"k" * 32).payload)
    assert got.commands == tuple(cmds) and got.start == frame and got.ack == 3 and len(data) <= pr.MAX_PACKET


def test_receiver_drops_and_counts():
    key = b"s" * 32
    r = pr.Receiver(key, session=9)
    good = pr.pack(pr.BYE, 9, 1, b"{}", key)
    assert r.accept(good) is not None
    assert r.accept(good) is None  # replayed
    assert r.accept(pr.pack(pr.BYE, 8, 2, b"{}", key)) is None  # another session
    assert r.accept(pr.pack(pr.BYE, 9, 3, b"{}", b"x" * 32)) is None  # forged: another key
    assert r.accept(good[:-1] + bytes([good[-1] ^ 1])) is None  # a flipped bit
    assert r.accept(b"\x00" * 2000) is None and r.accept(b"FD") is None
    late = pr.pack(pr.BYE, 9, 5, b"{}", key)
    assert r.accept(pr.pack(pr.BYE, 9, 6, b"{}", key)) is not None and r.accept(late) is not None  # reordered: taken
    assert r.dropped == Counter(replayed=1, session=1, forged=2, oversized=1, malformed=1)
    with pytest.raises(pr.PacketError, match="malformed"):
        pr.decode_command(b"\x00" * 48 + b"\xff\xff")
    nan = pr.encode_command(Command())[:0] + np.array([np.nan, 0, 0, 0, 0, 0]).tobytes() + b"\x00\x00"
    with pytest.raises(pr.PacketError, match="malformed"):
        pr.decode_command(nan)


def test_parse_address():
    assert parse_address("10.0.0.2") == ("10.0.0.2", 7531)
    assert parse_address("example.org:9000") == ("example.org", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    with pytest.raises(ValueError, match="HOST:PORT"):
        parse_address("host:0")


def _play_in_memory(models, rules, script, loss: float, latency: tuple[int, int], seed: int = 1):
    """Two rollback games, inputs carried by an in-memory link of ``latency`` (frames, lowest..highest) and ``loss``."""
    games = [RollbackGame(models, rules, k, delay=1, prediction=4, end_frame=FRAMES) for k in (0, 1)]
    rng, queue, seq = np.random.default_rng(seed), [], 0
    for tick in range(FRAMES * 3):
        for k, g in enumerate(games):
            while g.next_local <= g.frame + g.delay:
                g.add_local(script.command(k + 1, g.next_local))
            start, cmds = g.local_inputs(games[1 - k].ack() - 3)
            if rng.random() >= loss:
                heapq.heappush(queue, (tick + int(rng.integers(*latency)), seq, 1 - k, start, cmds))
                seq += 1
        while queue and queue[0][0] <= tick:
            _, _, to, start, cmds = heapq.heappop(queue)
            for i, c in enumerate(cmds):
                assert games[to].add_remote(start + i, c) in ("new", "duplicate")
        for g in games:
            g.advance()
        if all(g.finished for g in games):
            break
    return games


def test_rollback_plays_the_offline_motion(models, rules, script, offline):
    games = _play_in_memory(models, rules, script, loss=0.1, latency=(1, 5))
    for g in games:
        assert g.finished and g.frames_played() == FRAMES
        assert g.motion_sha256() == offline["motion_sha256"]
        assert g.stats.rollbacks > 0 and g.stats.longest <= 4  # it predicted wrong, rolled back, and it held
    assert [c for c in games[0].replay_commands()] == games[1].replay_commands()


def test_a_prediction_too_far_behind_stalls(models, rules, script):
    g = RollbackGame(models, rules, 0, delay=1, prediction=2)
    for _ in range(10):
        g.add_local(Command())
    assert g.advance() and g.advance() and g.advance()  # frame 0 is known (delay), 1 and 2 are predicted
    assert not g.advance() and g.frame == 3
    assert g.add_remote(1, Command()) == "new" and g.add_remote(1, Command(punch=True)) == "conflict"
    assert g.add_remote(-5, Command()) == "late"
    assert g.advance()


def test_a_negative_zero_stick_is_not_taken_for_the_prediction(models, rules):
    """-0.0 == 0.0, but the game turns by the stick's atan2: a real (-0.0, 0.0) after a predicted (0.0, 0.0) must roll
    back (a netplay match once desynced 268 frames after such a frame), and it is not a duplicate of (0.0, 0.0)."""
    g = RollbackGame(models, rules, 0, delay=1, prediction=4)
    for _ in range(4):
        g.add_local(Command())
    assert g.advance() and g.advance() and g.advance()  # frames 1 and 2 predicted as idle (0.0, 0.0)
    assert g.add_remote(1, Command(move=(-0.0, 0.0))) == "new"
    assert g.stats.mispredicted == 1 and g.rollback_from == 1
    assert g.add_remote(1, Command(move=(0.0, 0.0))) == "conflict"


def test_without_input_delay_a_corrected_first_frame_is_not_final(models, rules):
    """Input delay 0: frame 0 is predicted too; a correction of it leaves no frame final until the rollback ran."""
    g = RollbackGame(models, rules, 0, delay=0, prediction=4)
    for _ in range(3):
        g.add_local(Command())
    assert g.advance() and g.advance()
    assert g.add_remote(0, Command(move=(0.0, 0.5))) == "new" and g.rollback_from == 0
    assert g.final_frame() == -1
    g.advance()
    assert g.rollback_from is None and g.stats.rollbacks == 1 and g.final_frame() == 0


def test_probe_is_stable_and_names_what_differs(models, rules, my_probe):
    assert probe(models, rules) == my_probe
    assert len(my_probe["game"]) == 16 and set(my_probe["networks"]) >= {"generator", "locomotion"}
    assert any(line.startswith("CPU: ") for line in probe_lines(my_probe))
    other = json.loads(json.dumps(my_probe))
    assert differences(my_probe, other) == []
    other["networks"]["generator"] = "0" * 16
    other["cpu"]["flags"] = [f for f in other["cpu"]["flags"] if f != "avx512_vnni"] + ["amx_int8"]
    why = differences(my_probe, other)
    assert why[0].startswith(f"generator network output: {my_probe['networks']['generator']} here, 0000")
    assert any("CPU features only here" in w for w in why)


def _pair(models, rules, probes, settings_, emulation=None):
    host_link = Link(0, "127.0.0.1", emulation)
    join_link = Link(0, "127.0.0.1", emulation)
    logs: list[str] = []
    host = Peer(host_link, "host", models, rules, probes[0], settings_, log=logs.append)
    join = Peer(join_link, "join", models, rules, probes[1], Settings(), ("127.0.0.1", host_link.port), log=logs.append)
    return host, join, logs


def _tick_both(host, join, script, until, limit_s=60.0, paced=False):
    t = time.monotonic()
    while not until() and time.monotonic() - t < limit_s:
        host.tick(lambda f: script.command(1, f))
        join.tick(lambda f: script.command(2, f))
        if paced:
            time.sleep(1 / 30)


def test_two_peers_in_one_process_agree_with_offline(models, rules, script, offline, my_probe):
    host, join, logs = _pair(models, rules, (my_probe, my_probe), Settings(end_frame=FRAMES))
    try:
        _tick_both(host, join, script, lambda: host.status == join.status == "done")
    finally:
        host.close()
        join.close()
    assert host.status == join.status == "done", logs
    for p in (host, join):
        assert p.game.motion_sha256() == offline["motion_sha256"] and p.desync_frame is None
        assert p.checked >= FRAMES // 30 - 1
    assert any("joined" in line for line in logs)


def test_a_peer_with_other_motion_is_refused(models, rules, script, my_probe):
    theirs = json.loads(json.dumps(my_probe))
    theirs["networks"]["locomotion"] = "f" * 16
    host, join, logs = _pair(models, rules, (my_probe, theirs), Settings(end_frame=FRAMES))
    try:
        _tick_both(host, join, script, lambda: join.status == "failed", limit_s=10)
    finally:
        host.close()
        join.close()
    assert join.status == "failed" and host.game is None
    assert join.error.startswith("the host refused: locomotion network output: ")
    assert any(line.startswith("netplay: refused 127.0.0.1:") for line in logs)


def test_a_lost_peer_ends_the_match_with_a_message(models, rules, script, my_probe, monkeypatch):
    monkeypatch.setattr(peer_mod, "TIMEOUT_S", 0.5)
    host, join, logs = _pair(models, rules, (my_probe, my_probe), Settings())
    try:
        _tick_both(host, join, script, lambda: host.game is not None and host.game.frame > 20, limit_s=20)
        join.link.close()  # unplugged: no BYE
        t = time.monotonic()
        while host.status == "playing" and time.monotonic() - t < 5:
            host.tick(Command())
            time.sleep(0.02)
    finally:
        host.close()
    assert host.status == "failed" and host.error.startswith("connection lost: nothing from the other player")


def test_a_desync_is_caught_with_its_frame(models, rules, script, my_probe):
    host, join, logs = _pair(models, rules, (my_probe, my_probe), Settings(end_frame=FRAMES))
    try:
        _tick_both(host, join, script, lambda: join.game is not None, limit_s=10)
        g, simulate = join.game, join.game._simulate

        def drifting(frame: int) -> None:  # the joiner's CPU rounds one value of frame 45 otherwise, every time
            simulate(frame)
            if frame == 45:
                c = g.state.fighters[0].character
                c.root_pos = c.root_pos + [1e-9, 0.0, 0.0]

        g._simulate = drifting
        _tick_both(host, join, script, lambda: "failed" in (host.status, join.status), limit_s=30)
    finally:
        host.close()
        join.close()
    failed = [p for p in (host, join) if p.status == "failed"]
    assert failed and all(p.desync_frame == 60 for p in failed), [p.error for p in (host, join)]
    assert failed[0].error.startswith("desync at frame 60: state checksum ")


class _FakeLink:
    """A link whose datagrams are handed in by the test (the fuzzer) and whose sends are kept."""

    def __init__(self):
        self.inbox, self.outbox = [], []
        self.sent = self.received = self.lost = 0

    def send(self, data, addr, now=None):
        self.outbox.append(data)

    def flush(self, now=None):
        pass

    def receive(self):
        out, self.inbox = self.inbox, []
        return out

    def close(self):
        pass


@pytest.fixture(scope="module")
def playing_peer(models, rules, my_probe):
    """A host in a match whose joiner's inputs for frames 1..20 came in legitimately; the fuzzer then has a go."""
    link = _FakeLink()
    host = Peer(link, "host", models, rules, my_probe, Settings())
    addr = ("127.0.0.1", 40000)
    nonce = b"j" * 16
    hello = pr.pack(pr.HELLO, 0, 1, nonce + pr.encode_json({"protocol": pr.PROTOCOL, "probe": my_probe}), pr.HELLO_KEY)
    link.inbox.append((hello, addr))
    host.tick(Command())
    assert host.status == "playing"
    key = pr.session_key(host.nonce, nonce, host.session)
    legit = [Command(move=(0.0, 0.5))] * 20  # frames 1..20 (frame 0 is the input delay's idle frame)
    inputs = pr.encode_inputs(pr.Inputs(0, 0, 1, tuple(legit), 1, 0, 0))
    valid = pr.pack(pr.INPUT, host.session, 2, inputs, key)
    link.inbox.append((valid, addr))
    host.tick(Command())
    assert host.game.confirmed == 20
    return host, link, addr, valid, key, dict(host.game.inputs[1])


@settings(max_examples=10_000, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(
    kind=st.sampled_from(["random", "mutated", "replayed", "forged", "other_address"]),
    data=st.binary(min_size=0, max_size=1600),
    at=st.integers(0, 10_000),
)
def test_fuzzed_packets_are_dropped_and_counted(playing_peer, kind, data, at):
    host, link, addr, valid, key, legit = playing_peer
    before = sum(host.dropped().values())
    if kind == "random":
        packet = data
    elif kind == "mutated":
        b = bytearray(valid)
        b[at % len(b)] ^= 1 << (at % 8)
        packet = bytes(b[: len(b) - (at % 3)]) + data[:2]
    elif kind == "replayed":
        packet = valid
    elif kind == "forged":  # a well-formed packet under the wrong key, claiming other inputs
        evil = pr.encode_inputs(pr.Inputs(0, 0, 0, (Command(punch=True),) * 20, 1, 0, 0))
        packet = pr.pack(pr.INPUT, host.session, 10_000 + at, evil, data[:32] or b"x")
    else:
        packet = pr.pack(pr.INPUT, host.session, 20_000 + at, pr.encode_inputs(pr.Inputs(0, 0, 0, (), 1, 0, 0)), key)
    link.inbox.append((packet, addr if kind != "other_address" else ("10.9.9.9", 1)))
    host.receive()
    assert sum(host.dropped().values()) == before + 1  # every fuzzed datagram is dropped, and counted
    assert host.game.inputs[1] == legit and host.status == "playing"  # the joiner's inputs are as it sent them


def test_netplay_test_two_processes_through_a_bad_link(tmp_path):
    cmd = [sys.executable, "-m", "fightdemo.cli", "netplay-test", "--frames", "120", "--rtt-ms", "100"]
    cmd += ["--jitter-ms", "20", "--loss", "0.05", "--reorder", "0.02", "--out", str(tmp_path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("= offline") == 3 and "PASS" in out.stdout
    summary = json.loads((tmp_path / "netplay_test.json").read_text())
    assert summary["ok"] and all(p["desync_frame"] is None and p["frames"] == 120 for p in summary["peers"])


def test_emulation_refuses_nonsense():
    with pytest.raises(ValueError, match="loss"):
        Emulation(loss=1.5)
