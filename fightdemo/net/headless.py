"""Netplay without a window: one peer driven by an input script at 30 Hz, and ``fightdemo netplay-test``, two such
peers as two processes on 127.0.0.1 through an emulated link, checked against the offline run of the same script.

``python -m fightdemo.net.headless host|join ...`` runs one peer and writes its result as JSON; the test starts two,
then plays the script offline (``fightdemo run``) and compares the motion hashes.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

from fightdemo import resources
from fightdemo.net.link import Emulation, Link, add_link_args, parse_address

TICK_S = 1.0 / 30.0


def play_loop(peer, command, max_seconds: float, on_tick=None) -> None:
    """Tick ``peer`` at 30 Hz (catching up after a late tick, never bursting more than a few) until it is done,
    failed, or ``max_seconds`` pass."""
    start = nxt = time.monotonic()
    while peer.status not in ("done", "failed"):
        now = time.monotonic()
        if now - start > max_seconds:
            peer.fail(f"gave up after {max_seconds:.0f} s")
            break
        if now < nxt:
            time.sleep(min(nxt - now, TICK_S))
            continue
        peer.tick(command)
        if on_tick:
            on_tick(peer)
        nxt = max(nxt + TICK_S, now - 3 * TICK_S)


def peer_result(peer, seconds: float) -> dict:
    g = peer.game
    out = {
        "role": peer.role,
        "status": peer.status,
        "error": peer.error,
        "desync_frame": peer.desync_frame,
        "seconds": round(seconds, 2),
        "ticks": peer.ticks,
        "checksums_compared": peer.checked,
        "rtt_ms": round(peer.rtt_ms, 1),
        "dropped": dict(peer.dropped()),
        "packets": {"sent": peer.link.sent, "received": peer.link.received, "lost_on_the_link": peer.link.lost},
    }
    if g is not None:
        out |= {"frames": g.frames_played(), "motion_sha256": g.motion_sha256() if g.finished else None}
        out |= g.stats.row()
    return out


def run_peer(args: argparse.Namespace) -> int:
    from fightdemo.game.models import load_models
    from fightdemo.game.rules import load_rules
    from fightdemo.input.script import ScriptInput
    from fightdemo.net.peer import Peer, Settings
    from fightdemo.net.probe import probe

    script = ScriptInput(resources.script_path(args.script))
    models = load_models(args.models, threads=1)
    rules = None if args.no_rules else load_rules(args.rules)
    emulation = Emulation(args.rtt_ms, args.jitter_ms, args.loss, args.reorder, args.link_seed + (args.role == "join"))
    link = Link(args.port if args.role == "host" else 0, emulation=emulation)
    frames = args.frames or script.frames
    settings = Settings(args.delay, args.prediction, args.seed, frames)
    address = parse_address(args.address) if args.role == "join" else None
    peer = Peer(link, args.role, models, rules, probe(models, rules), settings, address, log=_log)
    slot = 1 if args.role == "host" else 2
    if args.role == "host":
        _log(f"netplay: listening on UDP port {link.port}")
    t = time.monotonic()
    try:
        play_loop(peer, lambda f: script.command(slot, f), args.timeout)
    finally:
        peer.close()
    result = peer_result(peer, time.monotonic() - t)
    if args.replay and peer.game is not None and peer.game.finished:
        from fightdemo.input.replay import write_replay

        write_replay(Path(args.replay), peer.game.replay_commands(), name=f"netplay {args.role}", seed=args.seed)
    text = json.dumps(result, indent=1)
    if args.json:
        Path(args.json).write_text(text)
    else:
        print(text)
    return 0 if peer.status == "done" and peer.desync_frame is None else 1


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def add_match_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--delay", type=int, default=1, help="frames of input delay (default 1)")
    p.add_argument("--prediction", type=int, default=4, help="frames the remote input may be predicted (default 4)")
    p.add_argument("--seed", type=int, default=0, help="the match's seed (the host's counts)")
    p.add_argument("--models", default=None, help="models folder (both peers need the same)")
    p.add_argument("--rules", default=None, help="match rules TOML (both peers need the same)")
    p.add_argument("--no-rules", action="store_true", help="no match: the plain fight")


def peer_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fightdemo.net.headless", description="One scripted netplay peer.")
    p.add_argument("role", choices=("host", "join"))
    p.add_argument("--port", type=int, default=0, help="host: UDP port to listen on")
    p.add_argument("--address", help="join: HOST[:PORT] of the host")
    p.add_argument("--script", default="showcase", help="input script (this peer plays its own fighter's part)")
    p.add_argument("--frames", type=int, help="frames to play (the host's counts; default the script's length)")
    p.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    p.add_argument("--json", help="write the result here instead of stdout")
    p.add_argument("--replay", help="write the match's commands as a replay script here")
    add_match_args(p)
    add_link_args(p)
    return p


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def netplay_test(args: argparse.Namespace) -> int:
    """Two peers as two processes through the emulated link, then the offline run; prints the comparison."""
    from fightdemo.game.models import load_models
    from fightdemo.game.rules import load_rules
    from fightdemo.game.runner import run
    from fightdemo.input.script import ScriptInput

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.random:  # both peers read the same seeded random script from a file
        from fightdemo.input.replay import script_toml
        from fightdemo.input.script import random_script

        path = out / "script.toml"
        path.write_text(script_toml(random_script(args.random, seed=args.seed)))
        args.script = str(path)
    script = ScriptInput(resources.script_path(args.script))
    frames = args.frames or script.frames
    port = args.port or free_port()
    common = ["--script", args.script, "--frames", str(frames), "--delay", str(args.delay)]
    common += ["--prediction", str(args.prediction), "--seed", str(args.seed), "--timeout", str(frames / 30 + 60)]
    common += ["--rtt-ms", str(args.rtt_ms), "--jitter-ms", str(args.jitter_ms), "--loss", str(args.loss)]
    common += ["--reorder", str(args.reorder), "--link-seed", str(args.link_seed)]
    if args.models:
        common += ["--models", args.models]
    if args.rules:
        common += ["--rules", args.rules]
    if args.no_rules:
        common.append("--no-rules")
    me = [sys.executable, "-m", "fightdemo.net.headless"]
    print(
        f"netplay test: {frames} frames of {Path(args.script).name}, round trip {args.rtt_ms:g} ms "
        f"+- {args.jitter_ms:g} ms, "
        f"{args.loss:.0%} loss, {args.reorder:.0%} reordered, input delay {args.delay}, prediction {args.prediction}",
        flush=True,
    )
    procs = []
    for role in ("host", "join"):
        extra = ["--port", str(port)] if role == "host" else ["--address", f"127.0.0.1:{port}"]
        extra += ["--json", str(out / f"{role}.json"), "--replay", str(out / f"{role}_replay.toml")]
        procs.append(subprocess.Popen([*me, role, *common, *extra], stderr=subprocess.PIPE, text=True))
        if role == "host":
            time.sleep(0.3)
    codes = [p.wait(timeout=frames / 30 + 180) for p in procs]
    logs = [p.stderr.read() for p in procs]
    results = []
    for role, code, log in zip(("host", "join"), codes, logs, strict=True):
        path = out / f"{role}.json"
        if not path.is_file():
            print(f"{role} peer failed (exit {code}):\n{log}", file=sys.stderr)
            return 1
        results.append(json.loads(path.read_text()))
    models = load_models(args.models, threads=1)
    rules = None if args.no_rules else load_rules(args.rules)
    offline = run(ScriptInput(resources.script_path(args.script)), models, frames=frames, rules=rules, seed=args.seed)
    replay = (
        run(ScriptInput(out / "host_replay.toml"), models, rules=rules, seed=args.seed)
        if (out / "host_replay.toml").is_file()
        else None
    )
    ok = True
    for r in results:
        same = r.get("motion_sha256") == offline["motion_sha256"]
        ok &= same and r["status"] == "done" and r["desync_frame"] is None
        per_s = r.get("rollbacks", 0) / max(r.get("frames", 1) / 30, 1e-9)
        stall = r.get("stalls", 0) / max(r.get("frames", 1), 1)
        print(
            f"{r['role']:>4}: {r['status']}{' (' + r['error'] + ')' if r['error'] else ''}, {r.get('frames', 0)} frames"
            f", motion {str(r.get('motion_sha256'))[:16]} {'=' if same else '!='} offline "
            f"{offline['motion_sha256'][:16]}; rollbacks {per_s:.1f}/s, longest {r.get('longest_rollback_frames', 0)}"
            f" frames / {r.get('longest_resimulation_ms', 0):.1f} ms, stalls {r.get('stalls', 0)} ({stall:.2%}), "
            f"time-sync waits {r.get('time_sync_waits', 0)}, checksums {r['checksums_compared']} compared, "
            f"rtt {r['rtt_ms']:.0f} ms, dropped {sum(r['dropped'].values())} {r['dropped'] or ''}"
        )
    if replay is not None:
        same = replay["motion_sha256"] == offline["motion_sha256"]
        ok &= same
        print(f"replay of the netplay match, offline: {replay['motion_sha256'][:16]} {'=' if same else '!='} offline")
    summary = {"frames": frames, "offline_motion_sha256": offline["motion_sha256"], "peers": results, "ok": ok}
    summary["replay_motion_sha256"] = replay["motion_sha256"] if replay else None
    (out / "netplay_test.json").write_text(json.dumps(summary, indent=1))
    print(f"{'PASS' if ok else 'FAIL'} (details: {out / 'netplay_test.json'})")
    return 0 if ok else 1


def register(sub) -> None:
    """``fightdemo netplay-test``."""
    p = sub.add_parser(
        "netplay-test",
        help="two netplay peers as two processes on 127.0.0.1 through an emulated link, against the offline run",
        description="Start a host and a joiner as two processes on 127.0.0.1, each playing its fighter's part of an "
        "input script at 30 Hz through an emulated link (round trip, jitter, loss, reordering; seeded), then play the "
        "same script offline. Prints per peer: rollbacks per second, the longest re-simulation, stalls, checksums "
        "compared, packets dropped, and its motion hash against the offline run's; exit 0 when both equal it.",
        epilog="example: fightdemo netplay-test --random 120   # 2 min, 100 ms round trip +- 20 ms, 5%% loss",
    )
    p.add_argument("--script", default="showcase", help="input script, a file or a shipped name (default showcase)")
    p.add_argument("--random", type=float, metavar="SECONDS", help="instead: a seeded random script of this length")
    p.add_argument("--frames", type=int, help="frames to play (default: the script's length)")
    p.add_argument("--out", default="runs/netplay_test", help="folder for both peers' results and replays")
    p.add_argument("--port", type=int, default=0, help="the host's UDP port (default: a free one)")
    add_match_args(p)
    add_link_args(p, rtt=100.0, jitter=20.0, loss=0.05)
    p.set_defaults(func=netplay_test)
    q = sub.add_parser(
        "probe",
        help="the determinism probe: CPU features and hashes two machines must share to play the same motion",
        description="Run a fixed input through each network and 60 frames of AI vs AI from the start marks, and print "
        "their hashes with the CPU features that choose onnxruntime's and numpy's kernels. Two machines (netplay "
        "peers, or the machine that made a replay and the one playing it) play the same motion when their probes "
        "match; the netplay handshake refuses a peer whose probe differs.",
    )
    q.add_argument("--models", default=None, help="models folder (default: the shipped models)")
    q.add_argument("--rules", default=None, help="match rules TOML (default: assets/rules.toml)")
    q.add_argument("--no-rules", action="store_true", help="probe the plain fight, without a match")
    q.add_argument("--json", action="store_true", help="the whole probe as JSON")
    q.set_defaults(func=show_probe)


def show_probe(args: argparse.Namespace) -> int:
    from fightdemo.game.models import load_models
    from fightdemo.game.rules import load_rules
    from fightdemo.net.probe import probe, probe_lines

    models = load_models(args.models, threads=1)
    p = probe(models, None if args.no_rules else load_rules(args.rules))
    print(json.dumps(p, indent=1) if args.json else "\n".join(probe_lines(p)))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = peer_parser().parse_args(argv)
    if args.role == "join" and not args.address:
        print("join needs --address HOST[:PORT]", file=sys.stderr)
        return 2
    return run_peer(args)


if __name__ == "__main__":
    sys.exit(main())
