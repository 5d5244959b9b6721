"""Sony pads read directly through hidapi: raw input-report parsing, and a pad that survives unplugging.

Why raw HID: it needs no window and no SDL mapping, so it also works headless and for pads glfw does
not map. Byte layouts follow the Linux kernel driver ``drivers/hid/hid-playstation.c`` (maintained
with Sony; ``struct dualshock4_input_report_{common,usb,bt}``, ``struct dualsense_input_report``,
``DS_BUTTONS*`` masks, ``ps_gamepad_hat_mapping``, ``dualshock4_parse_report`` and
``dualsense_parse_report``); product ids from ``drivers/hid/hid-ids.h``. Offsets below count from the
report id at byte 0, as hidapi returns it.

DualShock 4 (``DS4_INPUT_REPORT_*``):
  USB 0x01, 64 bytes, payload at 1 | Bluetooth 0x11, 78 bytes, payload at 3, CRC-32 in the last 4 |
  Bluetooth "minimal" 0x01, 10 bytes, payload at 1 (sent until the pad is switched to full reports).
  payload: +0 lx, +1 ly, +2 rx, +3 ry, +4 buttons0, +5 buttons1, +6 buttons2, +7 L2, +8 R2.
DualSense (``DS_INPUT_REPORT_*``):
  USB 0x01, 64 bytes, payload at 1 | Bluetooth 0x31, 78 bytes, payload at 2, CRC-32 in the last 4.
  payload: +0 lx, +1 ly, +2 rx, +3 ry, +4 L2, +5 R2, +6 sequence, +7 buttons0, +8 buttons1, +9 buttons2.
Both: sticks 0..255 (128 centred, y grows downwards), triggers 0..255. buttons0: low nibble the d-pad
hat (0 = N, clockwise to 7 = NW, 8+ = centred), bit 4 square, 5 cross, 6 circle, 7 triangle; buttons1:
bit 0 L1, 1 R1, 2 L2, 3 R2, 4 share/create, 5 options, 6 L3, 7 R3; buttons2: bit 0 PS, 1 touchpad click.
Bluetooth CRC: CRC-32 (zlib) over the seed byte 0xA1 followed by the report minus its last 4 bytes.

Malformed reports (wrong id or length, bad CRC) raise :class:`ReportError` from the parsers, so tests
and tools see why; :class:`HidPad` ignores them (a pad also sends other reports, e.g. the minimal one
around mode switches) and keeps the last good state - only read errors or silence disconnect it. It reads
every report since its last poll, and a button down in any of them counts for the command (:func:`latch_pad`),
so a tap between two polls is not lost.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from fightdemo.input.command import STICK_DEADZONE, TRIGGER_THRESHOLD, Command, apply_deadzone

SONY_VENDOR_ID = 0x054C
DS4_PRODUCT_IDS = (0x05C4, 0x09CC, 0x0BA0)  # DualShock 4 v1, v2, Sony USB wireless adapter
DS4_DONGLE_PRODUCT_ID = 0x0BA0
DUALSENSE_PRODUCT_IDS = (0x0CE6, 0x0DF2)  # DualSense, DualSense Edge (same input report)
READ_SIZE = 78  # largest input report (Bluetooth)

_BT_CRC_SEED = b"\xa1"
# report id, length -> payload offset, whether the report carries a CRC
_DS4_FRAMES = {(0x01, 64): (1, False), (0x11, 78): (3, True), (0x01, 10): (1, False)}
_DS_FRAMES = {(0x01, 64): (1, False), (0x31, 78): (2, True)}
# payload offsets: sticks, triggers, first buttons byte
_DS4_AXES, _DS4_TRIGGERS, _DS4_BUTTONS = (0, 1, 2, 3), (7, 8), 4
_DS_AXES, _DS_TRIGGERS, _DS_BUTTONS = (0, 1, 2, 3), (4, 5), 7
# hat value -> (x right, y up); 8 and above (the pad sends 8 or 15) are centred
_HAT = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))


class ReportError(ValueError):
    """An input report this parser does not handle (wrong id, wrong length, bad CRC)."""


class HidUnavailable(RuntimeError):
    """The ``hid`` module (PyPI package ``hidapi``) or its system library cannot be loaded."""


@dataclass(frozen=True)
class PadState:
    """A pad's controls, normalised: sticks in [-1, 1] with y up (forward) positive, triggers in [0, 1].

    Face buttons keep their PlayStation names; :attr:`a`/:attr:`b`/:attr:`x`/:attr:`y` give them by
    the Xbox positions the game maps (cross = A bottom, circle = B right, square = X left, triangle = Y top).
    """

    left: tuple[float, float] = (0.0, 0.0)
    right: tuple[float, float] = (0.0, 0.0)
    l2: float = 0.0
    r2: float = 0.0
    cross: bool = False
    circle: bool = False
    square: bool = False
    triangle: bool = False
    l1: bool = False
    r1: bool = False
    l3: bool = False
    r3: bool = False
    options: bool = False
    share: bool = False
    ps: bool = False
    touchpad: bool = False
    dpad: tuple[int, int] = (0, 0)  # x right, y up, each -1/0/1

    @property
    def a(self) -> bool:
        return self.cross

    @property
    def b(self) -> bool:
        return self.circle

    @property
    def x(self) -> bool:
        return self.square

    @property
    def y(self) -> bool:
        return self.triangle


def stick_axis(raw: int) -> float:
    """0..255 with 128 at rest -> [-1, 1], exact at 0, 128 and 255."""
    return (raw - 128) / (127.0 if raw >= 128 else 128.0)


def bt_crc_ok(report: bytes) -> bool:
    """Whether a Bluetooth input report's trailing little-endian CRC-32 matches its contents."""
    return zlib.crc32(_BT_CRC_SEED + report[:-4]) == int.from_bytes(report[-4:], "little")


def _payload(report: bytes | Sequence[int], frames: dict, model: str, check_crc: bool) -> tuple[bytes, int]:
    try:
        data = bytes(report) if not isinstance(report, int) else None
    except (ValueError, TypeError):
        data = None
    if data is None:
        raise ReportError(f"{model}: a report is bytes or a sequence of ints in 0..255, got {str(report)[:60]}")
    if not data:
        raise ReportError(f"{model}: empty report")
    key = (data[0], len(data))
    if key not in frames:
        known = ", ".join(f"0x{i:02X}/{n} bytes" for i, n in frames)
        raise ReportError(
            f"{model}: unhandled input report id 0x{data[0]:02X} with {len(data)} bytes (handled: {known})"
        )
    offset, has_crc = frames[key]
    if has_crc and check_crc and not bt_crc_ok(data):
        raise ReportError(f"{model}: Bluetooth report 0x{data[0]:02X} fails its CRC-32 check")
    return data, offset


def _state(data: bytes, off: int, axes: tuple[int, ...], triggers: tuple[int, int], buttons: int) -> PadState:
    lx, ly, rx, ry = (data[off + i] for i in axes)
    b0, b1, b2 = data[off + buttons], data[off + buttons + 1], data[off + buttons + 2]
    hat = b0 & 0x0F
    return PadState(
        left=(stick_axis(lx), -stick_axis(ly)),
        right=(stick_axis(rx), -stick_axis(ry)),
        l2=data[off + triggers[0]] / 255.0,
        r2=data[off + triggers[1]] / 255.0,
        square=bool(b0 & 0x10),
        cross=bool(b0 & 0x20),
        circle=bool(b0 & 0x40),
        triangle=bool(b0 & 0x80),
        l1=bool(b1 & 0x01),
        r1=bool(b1 & 0x02),
        share=bool(b1 & 0x10),
        options=bool(b1 & 0x20),
        l3=bool(b1 & 0x40),
        r3=bool(b1 & 0x80),
        ps=bool(b2 & 0x01),
        touchpad=bool(b2 & 0x02),
        dpad=_HAT[hat] if hat < 8 else (0, 0),
    )


def parse_ds4(report: bytes | Sequence[int], check_crc: bool = True) -> PadState:
    """Parse a DualShock 4 input report (USB 0x01/64, Bluetooth 0x11/78 or minimal 0x01/10)."""
    data, off = _payload(report, _DS4_FRAMES, "DualShock 4", check_crc)
    return _state(data, off, _DS4_AXES, _DS4_TRIGGERS, _DS4_BUTTONS)


def parse_dualsense(report: bytes | Sequence[int], check_crc: bool = True) -> PadState:
    """Parse a DualSense input report (USB 0x01/64 or Bluetooth 0x31/78)."""
    data, off = _payload(report, _DS_FRAMES, "DualSense", check_crc)
    return _state(data, off, _DS_AXES, _DS_TRIGGERS, _DS_BUTTONS)


def pad_kind(product_id: int) -> str:
    """``"ds4"`` or ``"dualsense"`` for a Sony product id; ValueError for anything else."""
    if product_id in DS4_PRODUCT_IDS:
        return "ds4"
    if product_id in DUALSENSE_PRODUCT_IDS:
        return "dualsense"
    raise ValueError(
        f"product id 0x{product_id:04X} is not a supported Sony pad (DualShock 4: {DS4_PRODUCT_IDS}, DualSense: "
        f"{DUALSENSE_PRODUCT_IDS})"
    )


def parse_report(report: bytes | Sequence[int], kind: str, check_crc: bool = True) -> PadState:
    """Parse a report of a pad of ``kind`` (see :func:`pad_kind`)."""
    if kind == "ds4":
        return parse_ds4(report, check_crc)
    if kind == "dualsense":
        return parse_dualsense(report, check_crc)
    raise ValueError(f"unknown pad kind {kind!r} (expected 'ds4' or 'dualsense')")


def ds4_dongle_has_pad(report: bytes | Sequence[int]) -> bool:
    """The Sony USB adapter streams USB reports even without a paired pad; status[1] bit 2 set = none."""
    data = bytes(report)
    return len(data) == 64 and not data[1 + 30] & 0x04


_PAD_BUTTONS = ("cross", "circle", "square", "triangle", "l1", "r1", "l3", "r3", "options", "share", "ps", "touchpad")


def latch_pad(earlier: PadState, later: PadState) -> PadState:
    """``later`` with the buttons and triggers down in ``earlier`` still down (sticks and d-pad are ``later``'s)."""
    return replace(
        later,
        l2=max(earlier.l2, later.l2),
        r2=max(earlier.r2, later.r2),
        **{b: getattr(earlier, b) or getattr(later, b) for b in _PAD_BUTTONS},
    )


def pad_to_command(
    state: PadState, deadzone: float = STICK_DEADZONE, trigger_threshold: float = TRIGGER_THRESHOLD
) -> Command:
    """Game mapping: left stick moves (L3 sprints), A/X/B/Y = punch/kick/signature/avoid, L2/R2 advanced, options
    pauses."""
    return Command(
        move=apply_deadzone(*state.left, deadzone),
        sprint=state.l3,
        aim=apply_deadzone(*state.right, deadzone),
        punch=state.a,
        kick=state.x,
        signature=state.b,
        avoid=state.y,
        advanced_l=state.l2 > trigger_threshold,
        advanced_r=state.r2 > trigger_threshold,
        trigger_l=state.l2,
        trigger_r=state.r2,
        pause=state.options,
    )


# --- devices -------------------------------------------------------------------------------------


def _hid() -> Any:
    try:
        import hid
    except ImportError as e:  # also raised when the bundled/system hidapi library fails to load
        raise HidUnavailable(
            f"raw HID pads need the 'hidapi' package (pip install hidapi; it provides the 'hid' module): {e}. "
            "Note the unrelated PyPI package 'hid' has a different API. On Linux, reading /dev/hidraw* also needs "
            "a udev rule granting access to Sony pads (vendor 054c)."
        ) from e
    if not hasattr(hid, "device"):
        raise HidUnavailable(
            "the imported 'hid' module has no hid.device(): install 'hidapi' (cython-hidapi), not the PyPI package "
            "'hid'"
        )
    return hid


@dataclass(frozen=True)
class PadInfo:
    """An attached pad as hidapi enumerates it."""

    vendor_id: int
    product_id: int
    path: bytes | None = None
    serial: str = ""
    name: str = ""

    @property
    def kind(self) -> str:
        return pad_kind(self.product_id)


def enumerate_pads() -> list[PadInfo]:
    """Attached DualShock 4 / DualSense pads, one entry per HID device path."""
    hid = _hid()
    pads, seen = [], set()
    for d in hid.enumerate(SONY_VENDOR_ID, 0):
        if d.get("product_id") not in DS4_PRODUCT_IDS + DUALSENSE_PRODUCT_IDS or d.get("path") in seen:
            continue
        seen.add(d.get("path"))
        pads.append(
            PadInfo(
                d["vendor_id"],
                d["product_id"],
                d.get("path"),
                d.get("serial_number") or "",
                d.get("product_string") or "",
            )
        )
    return pads


def _default_opener(info: PadInfo) -> Callable[[], Any]:
    hid = _hid()

    def open_device() -> Any:
        dev = hid.device()
        if info.path is not None:
            try:
                dev.open_path(info.path)
            except OSError:
                if not info.serial:  # the path changes when a pad is re-plugged; the serial does not
                    raise
                dev = hid.device()
                dev.open(info.vendor_id, info.product_id, info.serial)
        else:
            dev.open(info.vendor_id, info.product_id, info.serial or None)
        dev.set_nonblocking(True)
        return dev

    return open_device


class HidPad:
    """One Sony pad read with non-blocking hidapi reads; call :meth:`poll` once per step.

    Read errors (``OSError``/``IOError``, ``ValueError`` for a closed handle) or no report for
    ``stale_after_s`` (Sony pads stream reports continuously, ~250 Hz over USB) mark the pad
    disconnected: :meth:`command` then returns ``Command.idle(connected=False)`` and the pad is
    re-opened every ``reopen_every_s``. Nothing escapes :meth:`poll`; :attr:`last_error` says why.
    ``opener`` (returns an object with ``read(size)`` and ``close()``) and ``clock`` are injectable.
    """

    def __init__(
        self,
        info: PadInfo | None = None,
        *,
        opener: Callable[[], Any] | None = None,
        kind: str | None = None,
        stale_after_s: float = 1.0,
        reopen_every_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        deadzone: float = STICK_DEADZONE,
        trigger_threshold: float = TRIGGER_THRESHOLD,
    ) -> None:
        if info is None and (opener is None or kind is None):
            raise ValueError("HidPad needs a PadInfo, or both an opener and a kind")
        self.info = info
        self.kind = kind or info.kind
        self._opener = opener or _default_opener(info)
        self._dongle = info is not None and info.product_id == DS4_DONGLE_PRODUCT_ID
        self.stale_after_s, self.reopen_every_s, self._clock = stale_after_s, reopen_every_s, clock
        self.deadzone, self.trigger_threshold = deadzone, trigger_threshold
        self._dev: Any = None
        self._asked_full = False
        self._last_report = self._last_open_try = -float("inf")
        self.state: PadState | None = None  # last good state while connected
        self._latched: PadState | None = None  # the reports of the last poll latched together (None: none came)
        self.last_error = ""

    @classmethod
    def by_ids(cls, vendor_id: int = SONY_VENDOR_ID, product_id: int = DS4_PRODUCT_IDS[0], **kwargs: Any) -> HidPad:
        """The first attached pad with these ids (opened on the first poll)."""
        return cls(PadInfo(vendor_id, product_id), **kwargs)

    @property
    def connected(self) -> bool:
        return self._dev is not None

    def _disconnect(self, why: str, now: float) -> None:
        self.last_error, self._last_open_try = why, now  # wait reopen_every_s before the first retry
        dev, self._dev, self.state = self._dev, None, None
        try:
            dev.close()
        except Exception:  # closing a vanished device may fail any way it likes
            pass

    def _try_open(self, now: float) -> None:
        if now - self._last_open_try < self.reopen_every_s:
            return
        self._last_open_try = now
        try:
            self._dev = self._opener()
        except (OSError, ValueError) as e:
            self.last_error = f"open failed: {e}"
            return
        self._last_report, self.state, self.last_error, self._asked_full = now, PadState(), "", False

    def _ask_full_reports(self) -> None:
        """Over Bluetooth the pads start with the minimal 10-byte report. The kernel drivers read feature
        report 0x05 (Bluetooth calibration, 41 bytes) while setting a pad up, which (per hid-sony.c) moves
        it to the full report; done once here, best effort (not yet tried on hardware)."""
        self._asked_full = True
        try:
            self._dev.get_feature_report(0x05, 41)
        except (AttributeError, OSError, ValueError):
            pass

    def poll(self, max_reads: int = 64) -> None:
        """Drain pending reports: the newest good one is the state, the buttons down in any of them count for the
        command (:func:`latch_pad`); detect disconnects. Never raises for device trouble."""
        now = self._clock()
        self._latched = None
        if self._dev is None:
            self._try_open(now)
            if self._dev is None:
                return
        reports = []
        try:
            for _ in range(max_reads):
                data = self._dev.read(READ_SIZE)
                if not data:
                    break
                self._last_report = now
                reports.append(data)
        except (OSError, ValueError) as e:
            self._disconnect(f"read failed: {e}", now)
            return
        if not reports:
            if now - self._last_report > self.stale_after_s:
                self._disconnect(f"no report for {now - self._last_report:.1f} s", now)
            return
        newest = reports[-1]
        if len(newest) == 10 and newest[0] == 0x01 and not self._asked_full:
            self._ask_full_reports()
        for data in reports:
            state = self._parse(data)
            if state is not None:
                self.state = state
                self._latched = state if self._latched is None else latch_pad(self._latched, state)

    def _parse(self, data: Any) -> PadState | None:
        """One report's state (neutral for the USB adapter without a pad); None for a stray report."""
        if self._dongle and not ds4_dongle_has_pad(data):
            return PadState()  # adapter present, pad switched off: neutral, not an error
        try:
            return parse_report(data, self.kind)
        except ReportError as e:
            self.last_error = str(e)  # a stray report: keep the previous state
            return None

    def command(self, fighter: int | None = None) -> Command:
        """This pad's command (``fighter`` is accepted for :class:`InputSource` symmetry and ignored)."""
        if self._dev is None or self.state is None:
            return Command.idle(connected=False)
        return pad_to_command(self._latched or self.state, self.deadzone, self.trigger_threshold)

    def close(self) -> None:
        if self._dev is not None:
            self._disconnect("closed", self._clock())


class HidInput:
    """Fighters 1 and 2 on raw-HID pads: ``HidInput.attached()`` takes the first two enumerated ones.

    A fighter without a pad, or whose pad is unplugged, gets ``Command.idle(connected=False)``.
    """

    def __init__(self, pads: dict[int, HidPad]) -> None:
        self.pads = dict(pads)

    @classmethod
    def attached(cls, **kwargs: Any) -> HidInput:
        return cls({fighter: HidPad(info, **kwargs) for fighter, info in zip((1, 2), enumerate_pads(), strict=False)})

    def poll(self) -> None:
        for pad in self.pads.values():
            pad.poll()

    def command(self, fighter: int) -> Command:
        pad = self.pads.get(fighter)
        return pad.command() if pad is not None else Command.idle(connected=False)

    def close(self) -> None:
        for pad in self.pads.values():
            pad.close()
