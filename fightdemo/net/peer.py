"""One netplay peer: the handshake, then every 30 Hz tick its inputs out, the peer's in, one frame of rollback game.

The host (fighter 1) listens; the joiner (fighter 2) sends HELLO with its versions, models, rules and determinism
probe (:mod:`fightdemo.net.probe`). The host refuses a joiner whose probe differs, naming what differs, or answers
WELCOME with the match's settings (seed, input delay, prediction window, length); the joiner checks the host's probe
too. Then both send an INPUT packet every tick, holding every local command the other has not acknowledged, and
a CHECKSUM packet for every confirmed second. A checksum that differs is a desync: reported with its frame, the match
ends. No packet for :data:`TIMEOUT_S` seconds: the peer is lost.

:meth:`Peer.tick` does one tick's work and never blocks; the window and the headless runner call it at 30 Hz.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from fightdemo import __version__
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.input.command import Command
from fightdemo.net import protocol as pr
from fightdemo.net.link import Link
from fightdemo.net.probe import differences
from fightdemo.net.session import RollbackGame

TIMEOUT_S = 5.0  # no packet from the peer for this long: it is gone
HELLO_EVERY_S = 0.25
LINGER_S = 1.0  # after the match: keep sending inputs this long so the peer can confirm its last frames
FPS_MS = 1000.0 / 30.0
HANDSHAKE = (pr.HELLO, pr.WELCOME, pr.REFUSE)


@dataclass
class Settings:
    delay: int = 1
    prediction: int = 4
    seed: int = 0
    end_frame: int | None = None  # None: until the match is over


class Peer:
    """``role`` "host" (fighter 1, waits for a joiner) or "join" (fighter 2, connects to ``address``)."""

    def __init__(
        self,
        link: Link,
        role: str,
        models: Models,
        rules: Rules | None,
        probe: dict,
        settings: Settings,
        address: tuple | None = None,
        log=print,
    ) -> None:
        if role not in ("host", "join"):
            raise ValueError(f"role must be host or join, got {role!r}")
        if role == "join" and address is None:
            raise ValueError("a joiner needs the host's address")
        self.link, self.role, self.models, self.rules, self.probe = link, role, models, rules, probe
        self.settings, self.address, self.log = settings, address, log
        self.nonce = os.urandom(16)
        self.session: int | None = None
        self.key = pr.HELLO_KEY
        self.hello_receiver = pr.Receiver(pr.HELLO_KEY)  # handshake packets, before and during the match
        self.receiver: pr.Receiver | None = None  # the match's packets, once the session's key is known
        self.seq = 0
        self.game: RollbackGame | None = None
        self.status = "connecting"  # -> playing -> ending -> done | failed
        self.error = ""  # why it failed (refused, lost, desync)
        self.desync_frame: int | None = None
        self.started = self.last_heard = self.last_hello = time.monotonic()
        self.finished_at: float | None = None
        self.remote_ack = 0  # frames of ours the peer holds
        self.remote_frame = 0
        self.remote_time = 0  # the peer's clock in its newest packet, and when it came
        self.remote_time_at = 0.0
        self.rtt_ms = 0.0
        self.their_sums: dict[int, str] = {}
        self.checked = 0  # checksums compared
        self.rejected: Counter = Counter()  # packets that passed the tag but broke the protocol
        self.ticks = 0
        self.wait_cooldown = 0

    # -- helpers
    @property
    def local(self) -> int:
        return 0 if self.role == "host" else 1

    def _clock_ms(self) -> int:
        return int((time.monotonic() - self.started) * 1000) & 0xFFFFFFFF

    def _send(self, kind: int, payload: bytes) -> None:
        """Handshake packets go under the public hello key and session 0, the match's under the session's key."""
        self.seq += 1
        if kind in HANDSHAKE:
            data = pr.pack(kind, 0, self.seq, payload, pr.HELLO_KEY)
        else:
            data = pr.pack(kind, self.session or 0, self.seq, payload, self.key)
        self.link.send(data, self.address)

    def fail(self, why: str) -> None:
        """End the match with ``why`` (logged once): refused, lost, desynced, given up."""
        if self.status not in ("done", "failed"):
            self.status, self.error = "failed", why
            self.log(f"netplay: {why}")

    def dropped(self) -> Counter:
        """Every datagram not taken, by reason (tag, session, replay, malformed, protocol)."""
        match = self.receiver.dropped if self.receiver is not None else Counter()
        return self.hello_receiver.dropped + match + self.rejected

    def offer(self) -> dict:
        return {"fightdemo": __version__, "protocol": pr.PROTOCOL, "probe": self.probe}

    # -- the handshake
    def _hello(self, now: float) -> None:
        if now - self.last_hello >= HELLO_EVERY_S or self.seq == 0:
            self.last_hello = now
            self._send(pr.HELLO, self.nonce + pr.encode_json(self.offer()))

    def _on_hello(self, p: pr.Packet, addr: tuple) -> None:
        if len(p.payload) < 16:
            self.rejected["malformed"] += 1
            return
        offer = pr.decode_json(p.payload, 16)
        theirs = offer.get("probe") if isinstance(offer.get("probe"), dict) else {}
        why = differences(self.probe, theirs)
        if offer.get("protocol") != pr.PROTOCOL:
            why.insert(0, f"protocol {offer.get('protocol')} there, {pr.PROTOCOL} here")
        self.address = addr
        if why:
            self._send(pr.REFUSE, pr.encode_json({"reason": "; ".join(why)}))
            self.log(f"netplay: refused {addr[0]}:{addr[1]}: {'; '.join(why)}")
            return
        if self.session is None:
            self.session = int.from_bytes(os.urandom(4), "little") or 1
            self._join_nonce = p.payload[:16]
        s = self.settings
        welcome = {"session": self.session, "seed": s.seed, "delay": s.delay, "prediction": s.prediction,
                   "end_frame": s.end_frame, "probe": self.probe}  # fmt: skip
        self._send(pr.WELCOME, self.nonce + self._join_nonce + pr.encode_json(welcome))
        if self.game is None:
            self.log(f"netplay: {addr[0]}:{addr[1]} joined")
            self._start(pr.session_key(self.nonce, self._join_nonce, self.session))

    def _on_welcome(self, p: pr.Packet) -> None:
        if len(p.payload) < 32 or p.payload[16:32] != self.nonce:
            self.rejected["forged"] += 1  # not an answer to our HELLO
            return
        w = pr.decode_json(p.payload, 32)
        try:
            session, seed, delay, pred = (int(w[k]) for k in ("session", "seed", "delay", "prediction"))
            end = None if w.get("end_frame") is None else int(w["end_frame"])
        except (KeyError, TypeError, ValueError):
            self.rejected["malformed"] += 1
            return
        if not (0 <= delay <= 30 and 0 <= pred <= 30 and 0 < session < 2**32):
            self.rejected["malformed"] += 1
            return
        why = differences(self.probe, w.get("probe") if isinstance(w.get("probe"), dict) else {})
        if why:
            self.fail(f"the host plays other motion: {'; '.join(why)}")
            return
        self.session, self.settings = session, Settings(delay, pred, seed, end)
        self.log(f"netplay: joined {self.address[0]}:{self.address[1]}")
        self._start(pr.session_key(p.payload[:16], self.nonce, session))

    def _start(self, key: bytes) -> None:
        s = self.settings
        self.game = RollbackGame(
            self.models, self.rules, self.local, s.seed, s.delay, s.prediction, end_frame=s.end_frame
        )
        self.key = key
        self.receiver = pr.Receiver(key, self.session)
        self.status = "playing"

    # -- packets of the match
    def _on_inputs(self, p: pr.Packet) -> None:
        i = pr.decode_inputs(p.payload)
        g = self.game
        for k, c in enumerate(i.commands):
            res = g.add_remote(i.start + k, c)
            if res in ("conflict", "late"):
                self.rejected[res] += 1
                return
        self.remote_ack = max(self.remote_ack, i.ack)
        if i.frame >= self.remote_frame:
            self.remote_frame = i.frame
        if i.time_ms >= self.remote_time or self.remote_time - i.time_ms > 2**31:
            self.remote_time, self.remote_time_at = i.time_ms, time.monotonic()
        if i.echo_ms:
            rtt = (self._clock_ms() - i.echo_ms - i.echo_delay_ms) & 0xFFFFFFFF
            if rtt < 10_000:
                self.rtt_ms = rtt if not self.rtt_ms else 0.9 * self.rtt_ms + 0.1 * rtt

    def _on_checksum(self, p: pr.Packet) -> None:
        frame, value = pr.decode_checksum(p.payload)
        self.their_sums[frame] = value
        self._compare()

    def _compare(self) -> None:
        g = self.game
        for f in sorted(set(self.their_sums) & set(g.sums)):
            a, b = g.sums.pop(f), self.their_sums.pop(f)
            self.checked += 1
            if a != b and self.desync_frame is None:
                self.desync_frame = f
                self.fail(f"desync at frame {f}: state checksum {a} here, {b} there; the match ends")

    def receive(self) -> None:
        for data, addr in self.link.receive():
            handshake = len(data) > 3 and data[3] in HANDSHAKE
            if not handshake and self.receiver is None:
                self.hello_receiver.dropped["early"] += 1  # match packets before our handshake finished
                continue
            p = (self.hello_receiver if handshake else self.receiver).accept(data)
            if p is None:
                continue
            if self.address is not None and addr != self.address and p.type != pr.HELLO:
                self.rejected["address"] += 1
                continue
            try:
                if p.type == pr.HELLO and self.role == "host":
                    if self.game is None or addr == self.address:
                        self._on_hello(p, addr)
                    else:
                        self.rejected["busy"] += 1
                elif p.type == pr.WELCOME and self.role == "join" and self.game is None:
                    self._on_welcome(p)
                elif p.type == pr.REFUSE and self.role == "join" and self.game is None:
                    self.fail(f"the host refused: {pr.decode_json(p.payload).get('reason', '')}")
                elif p.type == pr.INPUT and self.game is not None:
                    self._on_inputs(p)
                elif p.type == pr.CHECKSUM and self.game is not None:
                    self._on_checksum(p)
                elif p.type == pr.BYE and self.game is not None:
                    if not self.game.finished:
                        reason = pr.decode_json(p.payload).get("reason", "left")
                        self.fail(f"the other player left ({reason})")
                    elif self.status == "ending":
                        self.status = "done"
                else:
                    self.rejected["unexpected"] += 1
                    continue
            except pr.PacketError as e:
                self.rejected[e.reason] += 1
                continue
            self.last_heard = time.monotonic()

    # -- the tick
    def tick(self, command: Command | Callable[[int], Command]) -> bool:
        """One 30 Hz tick with the local player's command (or a function of the frame it is for: scripted input);
        whether a frame was simulated."""
        now = time.monotonic()
        self.ticks += 1
        self.link.flush(now)
        self.receive()
        if self.status in ("done", "failed"):
            return False
        if self.game is None:
            if self.role == "join":
                self._hello(now)
            if self.role == "join" and now - self.started > TIMEOUT_S * 2:
                self.fail(f"no answer from {self.address[0]}:{self.address[1]} in {TIMEOUT_S * 2:.0f} s")
            return False
        if now - self.last_heard > TIMEOUT_S:
            self.fail(f"connection lost: nothing from the other player for {TIMEOUT_S:.0f} s")
            return False
        g = self.game
        while g.next_local <= g.frame + g.delay:
            g.add_local(command(g.next_local) if callable(command) else command)
        stepped = False
        if self.status == "playing":
            if self._ahead():
                g.stats.waits += 1
                g.roll_back()
            else:
                stepped = g.advance()
                if not stepped and not g.finished:
                    g.stats.stalls += 1
        self._send_inputs()
        for f, c in g.due_checksums():
            self._send(pr.CHECKSUM, pr.encode_checksum(f, c))
        self._compare()
        if g.finished and self.status == "playing":
            self.status, self.finished_at = "ending", now
        if self.status == "ending" and now - self.finished_at > LINGER_S:
            self._send(pr.BYE, pr.encode_json({"reason": "match over"}))
            self.status = "done"
        return stepped

    def _ahead(self) -> bool:
        """Time sync: this peer runs more than a frame ahead of the other (its frame plus half a round trip)."""
        if self.wait_cooldown > 0:
            self.wait_cooldown -= 1
            return False
        if not self.remote_time_at:
            return False
        since = (time.monotonic() - self.remote_time_at) * 1000 + self.rtt_ms / 2
        advantage = self.game.frame - (self.remote_frame + since / FPS_MS)
        if advantage > 1.0:
            self.wait_cooldown = 2
            return True
        return False

    def _send_inputs(self) -> None:
        g = self.game
        start, cmds = g.local_inputs(self.remote_ack)
        cmds = cmds[: pr.MAX_INPUTS]
        echo_delay = int((time.monotonic() - self.remote_time_at) * 1000) if self.remote_time_at else 0
        self._send(
            pr.INPUT,
            pr.encode_inputs(
                pr.Inputs(g.ack(), g.frame, start, tuple(cmds), self._clock_ms(), self.remote_time, echo_delay)
            ),
        )

    def close(self) -> None:
        if self.game is not None and self.status in ("playing", "ending"):
            for _ in range(3):
                self._send(pr.BYE, pr.encode_json({"reason": "quit"}))
        self.link.flush(time.monotonic() + 10.0)
        self.link.close()
