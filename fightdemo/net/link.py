"""A non-blocking UDP socket, optionally through an emulated link (latency, jitter, loss, reordering; seeded).

The emulation sits on the sending side: each datagram is dropped with probability ``loss`` or held for half the round
trip plus a uniform jitter, and sent when its time comes, so jitter reorders packets the way a real path does (and
``reorder`` holds a share of them one round trip longer). Two peers each emulating their own direction give the round
trip asked for.
"""

from __future__ import annotations

import argparse
import heapq
import socket
import time
from dataclasses import dataclass

import numpy as np

from fightdemo.net.protocol import MAX_PACKET

DEFAULT_PORT = 7531


@dataclass(frozen=True)
class Emulation:
    rtt_ms: float = 0.0  # round trip; each direction holds half of it
    jitter_ms: float = 0.0  # +- uniform, per packet
    loss: float = 0.0  # share of datagrams dropped
    reorder: float = 0.0  # share held an extra round trip (on top of jitter's reordering)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rtt_ms < 0 or self.jitter_ms < 0 or not 0 <= self.loss < 1 or not 0 <= self.reorder < 1:
            raise ValueError(f"emulated link needs rtt, jitter >= 0 and loss, reorder in [0, 1), got {self}")

    @property
    def active(self) -> bool:
        return bool(self.rtt_ms or self.jitter_ms or self.loss or self.reorder)


def parse_address(text: str, default_port: int = DEFAULT_PORT) -> tuple[str, int]:
    """``HOST``, ``HOST:PORT`` or ``[IPv6]:PORT`` as (host, port)."""
    host, port = text, default_port
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        if rest.startswith(":"):
            port = int(rest[1:])
    elif text.count(":") == 1:
        host, p = text.split(":")
        port = int(p)
    if not host or not 0 < port < 65536:
        raise ValueError(f"--join needs HOST or HOST:PORT, got {text!r}")
    return host, port


class Link:
    """A UDP endpoint: ``send`` (through the emulation), ``receive`` every datagram waiting, ``flush`` due ones."""

    def __init__(self, port: int = 0, host: str = "0.0.0.0", emulation: Emulation | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as e:
            self.sock.close()
            raise OSError(f"cannot listen on UDP port {port}: {e.strerror or e}") from None
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.emulation = emulation or Emulation()
        self.rng = np.random.default_rng(self.emulation.seed)
        self.held: list[tuple[float, int, bytes, tuple]] = []
        self.count = 0
        self.sent = self.received = self.lost = 0

    def send(self, data: bytes, addr: tuple, now: float | None = None) -> None:
        e = self.emulation
        if not e.active:
            self._send(data, addr)
            return
        if self.rng.random() < e.loss:
            self.lost += 1
            return
        delay = e.rtt_ms / 2 + (self.rng.uniform(-1, 1) * e.jitter_ms if e.jitter_ms else 0.0)
        if e.reorder and self.rng.random() < e.reorder:
            delay += e.rtt_ms
        t = (time.monotonic() if now is None else now) + max(delay, 0.0) / 1e3
        heapq.heappush(self.held, (t, self.count, data, addr))
        self.count += 1
        self.flush(now)

    def flush(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        while self.held and self.held[0][0] <= now:
            _, _, data, addr = heapq.heappop(self.held)
            self._send(data, addr)

    def _send(self, data: bytes, addr: tuple) -> None:
        try:
            self.sock.sendto(data, addr)
            self.sent += 1
        except OSError:  # the peer's port closed (ICMP unreachable), a full buffer: a lost datagram to UDP
            self.lost += 1

    def receive(self) -> list[tuple[bytes, tuple]]:
        out = []
        for _ in range(10_000):  # a flood is read over several ticks
            try:
                data, addr = self.sock.recvfrom(MAX_PACKET + 1)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send
                continue
            self.received += 1
            out.append((data, addr))
        return out

    def close(self) -> None:
        self.sock.close()


def add_link_args(p: argparse.ArgumentParser, rtt: float = 0.0, jitter: float = 0.0, loss: float = 0.0) -> None:
    g = p.add_argument_group("emulated link (each peer delays and drops what it sends)")
    g.add_argument(
        "--rtt-ms", type=float, default=rtt, help=f"round trip to add (ms; each direction holds half; default {rtt:g})"
    )
    g.add_argument(
        "--jitter-ms", type=float, default=jitter, help=f"+- uniform jitter per packet (ms; default {jitter:g})"
    )
    g.add_argument("--loss", type=float, default=loss, help=f"share of packets dropped (0..1; default {loss:g})")
    g.add_argument("--reorder", type=float, default=0.0, help="share of packets held an extra round trip (0..1)")
    g.add_argument("--link-seed", type=int, default=0, help="seed of the link's delays and drops")
