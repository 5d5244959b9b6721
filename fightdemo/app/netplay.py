"""Netplay in the window: ``fightdemo play --host [PORT]`` / ``--join HOST[:PORT]``.

:class:`WindowNetplay` opens the UDP link, computes this machine's determinism probe and runs one
:class:`~fightdemo.net.peer.Peer` tick per due 30 Hz step with the local player's command (player 1's keys or the
first gamepad, whichever fighter this peer plays). The window draws the peer's current state, the predicted frames
included; the banner says what the connection is doing, and when the match ends (over, the other player left, the
connection was lost, a desync, a refusal) the message stays on the title screen.
"""

from __future__ import annotations

from dataclasses import dataclass

from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.input.command import Command
from fightdemo.net.link import Emulation, Link, parse_address
from fightdemo.net.peer import Peer, Settings
from fightdemo.net.probe import probe


@dataclass(frozen=True)
class NetplayOptions:
    host: int | None = None  # the UDP port to listen on (host), or None
    join: str | None = None  # HOST[:PORT] of the host (joiner), or None
    delay: int = 1
    prediction: int = 4
    emulation: Emulation = Emulation()
    seed: int = 0

    def __post_init__(self) -> None:
        if (self.host is None) == (self.join is None):
            raise ValueError("netplay needs exactly one of --host [PORT] and --join HOST[:PORT]")
        if not 0 <= self.delay <= 30 or not 0 <= self.prediction <= 30:
            raise ValueError(f"--input-delay and --prediction must be 0..30, got {self.delay}, {self.prediction}")


class WindowNetplay:
    """One peer driven by the window's clock."""

    def __init__(self, options: NetplayOptions, models: Models, rules: Rules | None, log=print) -> None:
        self.options = options
        role = "host" if options.host is not None else "join"
        address = parse_address(options.join) if options.join else None
        self.link = Link(options.host if options.host is not None else 0, emulation=options.emulation)
        self.peer = Peer(
            self.link,
            role,
            models,
            rules,
            probe(models, rules),
            Settings(options.delay, options.prediction, options.seed),
            address,
            log=log,
        )
        self.where = f"port {self.link.port}" if address is None else f"{address[0]}:{address[1]}"
        if role == "host":
            log(
                f"netplay: waiting for a player on UDP port {self.link.port} "
                f"(they type: fightdemo play --join THIS_HOST:{self.link.port})"
            )

    @property
    def local(self) -> int:
        """The fighter (0 or 1) this window's player controls."""
        return self.peer.local

    def tick(self, command: Command) -> bool:
        """One 30 Hz tick with the local command; whether a frame was simulated."""
        return self.peer.tick(command)

    @property
    def state(self):
        """The game as this peer sees it now (None before the handshake)."""
        return self.peer.game.state if self.peer.game is not None else None

    @property
    def over(self) -> bool:
        return self.peer.status in ("done", "failed")

    def banner(self) -> str:
        """What the screen says about the connection ("" while the match plays)."""
        p = self.peer
        if p.status == "connecting":
            return (
                f"WAITING FOR A PLAYER ON {self.where.upper()}" if p.role == "host" else f"CONNECTING TO {self.where}"
            )
        if p.status == "failed":
            return p.error.upper()
        return ""

    def status_line(self) -> str:
        """A one-line summary for the terminal at the end."""
        p, g = self.peer, self.peer.game
        if g is None:
            return f"netplay: {p.status}{': ' + p.error if p.error else ''}"
        s = g.stats
        return (
            f"netplay: {p.status}{' (' + p.error + ')' if p.error else ''}; {g.frame} frames, {s.rollbacks} rollbacks "
            f"(longest {s.longest} frames), {s.stalls} stalls, {p.checked} checksums compared, round trip "
            f"{p.rtt_ms:.0f} ms, {sum(p.dropped().values())} packets dropped"
        )

    def close(self) -> None:
        self.peer.close()
