"""The netplay wire format: small UDP datagrams, each checked before anything in it is used.

Every packet: ``b"FD"``, protocol version (u8), type (u8), session id (u32), sequence number (u32), the payload, and an
8-byte keyed BLAKE2b tag over all of it. Before the handshake the tag's key is public (:data:`HELLO_KEY`: it catches
corruption, not forgery); after it the key is derived from both peers' random nonces, so a packet from anyone who did
not take part in the handshake fails the tag. :class:`Receiver` drops, and counts by reason, anything malformed,
oversized, of another session, forged or replayed (a sequence number seen before or too old); reordered packets are
accepted.

Types: ``HELLO`` (joiner -> host: nonce and a JSON offer with versions, models, rules and the determinism probe),
``WELCOME`` (host -> joiner: nonce and the JSON settings of the match) or ``REFUSE`` (a JSON reason), ``INPUT`` (the
sender's inputs for a run of frames, its acknowledgement of ours, its frame and clock for time sync), ``CHECKSUM`` (a
confirmed frame's state checksum), ``BYE`` (a JSON reason).

A :class:`~fightdemo.input.command.Command` travels as 50 bytes: sticks and triggers as float64, exactly as sampled, and
the buttons as bits; so a netplay match plays the motion of ``fightdemo run`` over the same commands.
"""

from __future__ import annotations

import hashlib
import json
import struct
from collections import Counter
from dataclasses import dataclass, field

from fightdemo.input.command import Command

PROTOCOL = 1
MAGIC = b"FD"
HELLO, WELCOME, REFUSE, INPUT, CHECKSUM, BYE = range(1, 7)
TYPES = {HELLO: "hello", WELCOME: "welcome", REFUSE: "refuse", INPUT: "input", CHECKSUM: "checksum", BYE: "bye"}
HELLO_KEY = b"fightdemo netplay hello"
MAX_PACKET = 1400  # bytes: below a typical path MTU; larger datagrams are dropped unread
MAX_INPUTS = 24  # commands in one INPUT packet (the oldest unacknowledged first)
TAG = 8
_HEADER = struct.Struct("<2sBBII")
_INPUT = struct.Struct("<IIIIIHB")  # ack, frame, start, time_ms, echo_ms, echo_delay_ms, count
_CHECKSUM = struct.Struct("<I8s")
_COMMAND = struct.Struct("<ddddddH")
COMMAND_BYTES = _COMMAND.size
_BITS = ("punch", "kick", "signature", "avoid", "advanced_l", "advanced_r", "sprint", "pause", "connected", "ai")
REPLAY_WINDOW = 1024  # sequence numbers behind the newest that are still accepted (once each)


class PacketError(ValueError):
    """A datagram that is not a valid packet; ``reason`` is the drop counter it goes to."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


def encode_command(c: Command) -> bytes:
    bits = sum(1 << i for i, name in enumerate(_BITS) if getattr(c, name))
    return _COMMAND.pack(*c.move, *c.aim, c.trigger_l, c.trigger_r, bits)


def decode_command(b: bytes) -> Command:
    mx, my, ax, ay, tl, tr, bits = _COMMAND.unpack(b)
    if bits >> len(_BITS):
        raise PacketError("malformed", f"command button bits {bits:#x}")
    flags = {name: bool(bits >> i & 1) for i, name in enumerate(_BITS)}
    try:
        return Command(move=(mx, my), aim=(ax, ay), trigger_l=tl, trigger_r=tr, **flags)
    except ValueError as e:  # out of range, NaN
        raise PacketError("malformed", str(e)) from None


@dataclass(frozen=True)
class Packet:
    type: int
    session: int
    seq: int
    payload: bytes


@dataclass(frozen=True)
class Inputs:
    """An INPUT packet's content: the sender's commands for frames ``start`` .. ``start + len(commands) - 1``."""

    ack: int  # we hold all of the receiver's inputs before this frame
    frame: int  # the sender's next frame to simulate
    start: int
    commands: tuple[Command, ...]
    time_ms: int = 0  # the sender's clock
    echo_ms: int = 0  # the newest time_ms the sender got from the receiver
    echo_delay_ms: int = 0  # how long it held that before sending this


def tag(key: bytes, data: bytes) -> bytes:
    return hashlib.blake2b(data, key=key[:64], digest_size=TAG).digest()


def session_key(host_nonce: bytes, join_nonce: bytes, session: int) -> bytes:
    return hashlib.blake2b(host_nonce + join_nonce + struct.pack("<I", session), digest_size=32).digest()


def pack(kind: int, session: int, seq: int, payload: bytes, key: bytes) -> bytes:
    body = _HEADER.pack(MAGIC, PROTOCOL, kind, session, seq & 0xFFFFFFFF) + payload
    if len(body) + TAG > MAX_PACKET:
        raise ValueError(f"a {TYPES[kind]} packet of {len(body) + TAG} bytes is over {MAX_PACKET}")
    return body + tag(key, body)


def unpack(data: bytes, key: bytes) -> Packet:
    """The packet in ``data`` if its header, size and tag are right (else :class:`PacketError`)."""
    if len(data) > MAX_PACKET:
        raise PacketError("oversized", f"{len(data)} bytes")
    if len(data) < _HEADER.size + TAG:
        raise PacketError("malformed", f"{len(data)} bytes")
    magic, version, kind, session, seq = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PacketError("malformed", "not a fightdemo packet")
    if version != PROTOCOL:
        raise PacketError("version", f"protocol {version}, this is {PROTOCOL}")
    if kind not in TYPES:
        raise PacketError("malformed", f"type {kind}")
    body, got = data[:-TAG], data[-TAG:]
    if tag(key, body) != got:
        raise PacketError("forged", "tag does not match")
    return Packet(kind, session, seq, body[_HEADER.size :])


def encode_json(obj: dict) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode()


def decode_json(payload: bytes, skip: int = 0) -> dict:
    try:
        obj = json.loads(payload[skip:])
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise PacketError("malformed", f"JSON: {e}") from None
    if not isinstance(obj, dict):
        raise PacketError("malformed", "JSON payload is not an object")
    return obj


def encode_inputs(i: Inputs) -> bytes:
    if len(i.commands) > MAX_INPUTS:
        raise ValueError(f"at most {MAX_INPUTS} inputs in one packet, got {len(i.commands)}")
    head = _INPUT.pack(
        i.ack, i.frame, i.start, i.time_ms & 0xFFFFFFFF, i.echo_ms & 0xFFFFFFFF, min(i.echo_delay_ms, 65535),
        len(i.commands),
    )  # fmt: skip
    return head + b"".join(encode_command(c) for c in i.commands)


def decode_inputs(payload: bytes) -> Inputs:
    if len(payload) < _INPUT.size:
        raise PacketError("malformed", "short input packet")
    ack, frame, start, t, echo, delay, count = _INPUT.unpack_from(payload)
    if count > MAX_INPUTS or len(payload) != _INPUT.size + count * COMMAND_BYTES:
        raise PacketError("malformed", f"input packet of {len(payload)} bytes for {count} commands")
    cmds = tuple(
        decode_command(payload[_INPUT.size + k * COMMAND_BYTES : _INPUT.size + (k + 1) * COMMAND_BYTES])
        for k in range(count)
    )
    return Inputs(ack, frame, start, cmds, t, echo, delay)


def encode_checksum(frame: int, value: str) -> bytes:
    return _CHECKSUM.pack(frame, bytes.fromhex(value))


def decode_checksum(payload: bytes) -> tuple[int, str]:
    if len(payload) != _CHECKSUM.size:
        raise PacketError("malformed", "checksum packet size")
    frame, value = _CHECKSUM.unpack(payload)
    return frame, value.hex()


@dataclass
class Receiver:
    """Checks incoming datagrams of one session: tag, session id, once-only sequence numbers; counts the drops."""

    key: bytes
    session: int | None = None  # None: before the handshake (any session id)
    newest: int = -1
    seen: set[int] = field(default_factory=set)
    dropped: Counter = field(default_factory=Counter)

    def accept(self, data: bytes) -> Packet | None:
        """The packet, or None (dropped and counted) when it is not one this session takes."""
        try:
            p = unpack(data, self.key)
        except PacketError as e:
            self.dropped[e.reason] += 1
            return None
        if self.session is not None and p.session != self.session:
            self.dropped["session"] += 1
            return None
        if p.seq in self.seen or p.seq <= self.newest - REPLAY_WINDOW:
            self.dropped["replayed"] += 1
            return None
        self.seen.add(p.seq)
        if p.seq > self.newest:
            self.newest = p.seq
            if len(self.seen) > 2 * REPLAY_WINDOW:
                self.seen = {s for s in self.seen if s > self.newest - REPLAY_WINDOW}
        return p
