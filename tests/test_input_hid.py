"""Raw HID parsing on reports built byte by byte from hid-playstation.c's layout (offsets from the report id)."""

import sys
import zlib

import pytest

from fightdemo.input import (
    Command,
    HidInput,
    HidPad,
    HidUnavailable,
    PadState,
    ReportError,
    pad_to_command,
    parse_report,
)
from fightdemo.input.hid import PadInfo, enumerate_pads, parse_ds4, parse_dualsense, stick_axis

SQUARE, CROSS, CIRCLE, TRIANGLE = 0x10, 0x20, 0x40, 0x80
L1, R1, L2B, R2B, SHARE, OPTIONS, L3, R3 = 0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80
PS, TOUCHPAD = 0x01, 0x02


def _crc(r: bytearray) -> bytes:
    r[-4:] = zlib.crc32(b"\xa1" + bytes(r[:-4])).to_bytes(4, "little")
    return bytes(r)


def ds4(lx=128, ly=128, rx=128, ry=128, hat=8, face=0, b1=0, b2=0, l2=0, r2=0, bt=False):
    """USB: 0x01, 64 bytes, payload at 1. Bluetooth: 0x11, 78 bytes, 2 more header bytes, CRC-32 at the end."""
    r = bytearray(78 if bt else 64)
    r[0], p = (0x11, 3) if bt else (0x01, 1)
    if bt:
        r[1] = 0xC0  # poll-rate / flags byte, ignored
    r[p + 0], r[p + 1], r[p + 2], r[p + 3] = lx, ly, rx, ry
    r[p + 4], r[p + 5], r[p + 6] = face | hat, b1, b2
    r[p + 7], r[p + 8] = l2, r2
    return _crc(r) if bt else bytes(r)


def dualsense(lx=128, ly=128, rx=128, ry=128, l2=0, r2=0, hat=8, face=0, b1=0, b2=0, bt=False):
    """USB: 0x01, 64 bytes: sticks 1-4, triggers 5-6, sequence 7, buttons 8-10. Bluetooth: 0x31, 78 bytes, one byte
    later, CRC."""
    r = bytearray(78 if bt else 64)
    r[0], p = (0x31, 2) if bt else (0x01, 1)
    r[p + 0], r[p + 1], r[p + 2], r[p + 3], r[p + 4], r[p + 5] = lx, ly, rx, ry, l2, r2
    r[p + 6] = 0x5A  # sequence number, ignored
    r[p + 7], r[p + 8], r[p + 9] = face | hat, b1, b2
    return _crc(r) if bt else bytes(r)


BUILDERS = {"ds4": ds4, "dualsense": dualsense}
HATS = {
    0: (0, 1),
    1: (1, 1),
    2: (1, 0),
    3: (1, -1),
    4: (0, -1),
    5: (-1, -1),
    6: (-1, 0),
    7: (-1, 1),
    8: (0, 0),
    15: (0, 0),
}


def test_stick_axis_is_exact_at_rest_and_ends():
    assert (stick_axis(0), stick_axis(128), stick_axis(255)) == (-1.0, 0.0, 1.0)


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
@pytest.mark.parametrize("bt", [False, True])
def test_centred_report_is_neutral(kind, bt):
    s = parse_report(BUILDERS[kind](bt=bt), kind)
    assert s == PadState()
    assert pad_to_command(s) == Command.idle()


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
def test_full_deflections_with_y_up_positive(kind):
    b = BUILDERS[kind]
    assert parse_report(b(lx=0, ly=0), kind).left == (-1.0, 1.0)  # left stick up-left (HID y grows downwards)
    assert parse_report(b(lx=255, ly=255), kind).left == (1.0, -1.0)
    assert parse_report(b(rx=255, ry=0), kind).right == (1.0, 1.0)
    c = pad_to_command(parse_report(b(lx=128, ly=0, rx=0, ry=128), kind))
    assert c.move == (0.0, 1.0) and c.aim == (-1.0, 0.0)


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
@pytest.mark.parametrize(
    ("mask", "field", "action"),
    [(CROSS, "a", "punch"), (SQUARE, "x", "kick"), (CIRCLE, "b", "signature"), (TRIANGLE, "y", "avoid")],
)
def test_each_face_button(kind, mask, field, action):
    s = parse_report(BUILDERS[kind](face=mask), kind)
    assert getattr(s, field)
    assert sum(map(bool, (s.cross, s.circle, s.square, s.triangle))) == 1 and s.dpad == (0, 0)
    assert pad_to_command(s).buttons() == {action}


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
def test_shoulder_stick_and_system_buttons(kind):
    b = BUILDERS[kind]
    for mask, name in [(L1, "l1"), (R1, "r1"), (SHARE, "share"), (OPTIONS, "options"), (L3, "l3"), (R3, "r3")]:
        s = parse_report(b(b1=mask), kind)
        assert [n for n in ("l1", "r1", "share", "options", "l3", "r3") if getattr(s, n)] == [name]
    assert parse_report(b(b2=PS), kind).ps and parse_report(b(b2=TOUCHPAD), kind).touchpad
    assert pad_to_command(parse_report(b(b1=L3), kind)).sprint
    assert pad_to_command(parse_report(b(b1=OPTIONS), kind)).pause


def test_ds4_report_counter_bits_press_nothing():
    s = parse_ds4(ds4(b2=0xFC))  # buttons2 bits 2-7 are a report counter
    assert not s.ps and not s.touchpad


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
def test_triggers_are_analog_with_threshold(kind):
    b = BUILDERS[kind]
    s = parse_report(b(l2=255, r2=0, b1=L2B), kind)
    assert (s.l2, s.r2) == (1.0, 0.0)
    c = pad_to_command(s)
    assert c.advanced_l and not c.advanced_r and c.trigger_l == 1.0
    assert not pad_to_command(parse_report(b(r2=120), kind)).advanced_r  # 0.47 < 0.5
    c = pad_to_command(parse_report(b(r2=140), kind))
    assert c.advanced_r and 0.54 < c.trigger_r < 0.56


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
@pytest.mark.parametrize(("hat", "dpad"), HATS.items())
def test_dpad_hat_values(kind, hat, dpad):
    s = parse_report(BUILDERS[kind](hat=hat, face=CROSS), kind)
    assert s.dpad == dpad and s.cross  # the hat nibble and face bits share one byte


def test_layouts_differ_between_models():
    # DualSense triggers sit where DS4 buttons are: its report must not be read with the DS4 layout
    r = dualsense(l2=255)
    assert parse_dualsense(r).l2 == 1.0
    wrong = parse_ds4(r)
    assert wrong.l2 != 1.0 and wrong.cross  # byte 5 read as the DS4 buttons byte


def test_ds4_bluetooth_minimal_report():
    r = bytes([0x01, 128, 0, 128, 128, CIRCLE | 2, R1, 0, 0, 255])  # 10 bytes: id + first 9 payload bytes
    s = parse_ds4(r)
    assert s.left == (0.0, 1.0) and s.circle and s.dpad == (1, 0) and s.r1 and s.r2 == 1.0


@pytest.mark.parametrize(
    ("kind", "report", "match"),
    [
        ("ds4", ds4()[:63], "0x01 with 63 bytes"),
        ("ds4", b"\x02" + ds4()[1:], "0x02 with 64 bytes"),
        ("ds4", b"", "empty"),
        ("dualsense", dualsense() + b"\x00", "0x01 with 65 bytes"),
        ("dualsense", b"\x11" + bytes(77), "0x11 with 78 bytes"),  # a DS4 Bluetooth report is not a DualSense one
        ("dualsense", bytes([0x31]) + dualsense(bt=True)[1:], None),  # sanity: id byte unchanged parses
    ],
)
def test_wrong_id_or_length_raises_a_clear_error(kind, report, match):
    if match is None:
        parse_report(report, kind)
        return
    with pytest.raises(ReportError, match=match):
        parse_report(report, kind)


@pytest.mark.parametrize("kind", ["ds4", "dualsense"])
def test_bluetooth_crc_is_checked(kind):
    r = bytearray(BUILDERS[kind](bt=True, face=CROSS))
    r[10] ^= 0xFF
    with pytest.raises(ReportError, match="CRC"):
        parse_report(bytes(r), kind)
    assert parse_report(bytes(r), kind, check_crc=False).cross


def test_unknown_kind_and_product():
    with pytest.raises(ValueError, match="unknown pad kind"):
        parse_report(ds4(), "xbox")
    with pytest.raises(ValueError, match="0x1234"):
        _ = PadInfo(0x054C, 0x1234).kind
    assert PadInfo(0x054C, 0x09CC).kind == "ds4" and PadInfo(0x054C, 0x0CE6).kind == "dualsense"


# --- HidPad with fake devices ------------------------------------------------------------------------


class FakeDevice:
    def __init__(self, reports=()):
        self.queue = list(reports)
        self.fail: Exception | None = None
        self.closed = False

    def read(self, size):
        assert size >= 64
        if self.fail is not None:
            raise self.fail
        return list(self.queue.pop(0)) if self.queue else []

    def close(self):
        self.closed = True


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def make_pad(devices, kind="ds4", **kw):
    clock = Clock()
    it = iter(devices)

    def opener():
        dev = next(it, None)
        if dev is None:
            raise OSError("open failed")
        return dev

    return HidPad(opener=opener, kind=kind, clock=clock, **kw), clock


def test_pad_reads_the_newest_report_and_every_press_since_the_last_poll():
    dev = FakeDevice([ds4(face=CROSS, lx=0), ds4(face=SQUARE, lx=255)])
    pad, _ = make_pad([dev])
    pad.poll()
    assert pad.connected and pad.command() == Command(move=(1.0, 0.0), kick=True, punch=True)  # cross was tapped
    assert pad.state.square and not pad.state.cross  # the state is the newest report
    dev.queue.append(ds4(lx=255))
    pad.poll()
    assert pad.command() == Command(move=(1.0, 0.0))  # released: the tap counted once
    pad.poll()  # no new report: the last state holds
    assert pad.command() == Command(move=(1.0, 0.0))


def test_read_error_disconnects_without_raising():
    dev = FakeDevice([ds4(face=CROSS)])
    pad, clock = make_pad([dev])
    pad.poll()
    assert pad.command().punch
    dev.fail = OSError("read error")
    clock.t = 0.033
    pad.poll()  # must not raise
    assert pad.command() == Command.idle(connected=False)
    assert dev.closed and "read error" in pad.last_error


def test_closed_handle_value_error_disconnects():
    dev = FakeDevice()
    pad, _ = make_pad([dev], kind="dualsense")
    pad.poll()
    dev.fail = ValueError("not open")
    pad.poll()
    assert not pad.command().connected


def test_silence_for_too_long_disconnects_then_reopens():
    first, second = FakeDevice([ds4(face=TRIANGLE)]), FakeDevice([ds4(face=CIRCLE)])
    pad, clock = make_pad([first, second], stale_after_s=1.0, reopen_every_s=0.5)
    pad.poll()
    assert pad.command().avoid
    clock.t = 0.9
    pad.poll()  # empty read, but not yet stale: last state is kept
    assert pad.command().avoid and pad.command().connected
    clock.t = 1.2
    pad.poll()
    assert not pad.command().connected and "no report" in pad.last_error
    clock.t = 1.5  # too soon to retry opening
    pad.poll()
    assert not pad.connected
    clock.t = 1.8
    pad.poll()  # re-opened and read
    assert pad.command() == Command(signature=True)


def test_failed_open_is_a_disconnect_not_an_exception():
    pad, _ = make_pad([])
    pad.poll()
    assert pad.command() == Command.idle(connected=False) and "open failed" in pad.last_error


def test_stray_report_is_ignored_and_keeps_the_last_state():
    dev = FakeDevice([ds4(face=CROSS)])
    pad, _ = make_pad([dev])
    pad.poll()
    dev.queue.append(b"\x05" + bytes(31))  # some other report id
    pad.poll()
    assert pad.command().punch and "0x05" in pad.last_error


def test_minimal_bluetooth_report_asks_once_for_full_reports():
    minimal = bytes([0x01, 128, 128, 128, 128, 8 | CROSS, 0, 0, 0, 0])
    dev = FakeDevice([minimal, minimal])
    asked = []
    dev.get_feature_report = lambda rid, size: asked.append((rid, size)) or [rid] + [0] * (size - 1)
    pad, _ = make_pad([dev])
    pad.poll()
    pad.poll()
    assert pad.command().punch and asked == [(0x05, 41)]


def test_dongle_without_a_paired_pad_reads_neutral():
    r = bytearray(ds4(face=CROSS))
    r[31] |= 0x04  # status[1] bit 2: no pad behind the USB adapter
    pad, _ = make_pad([FakeDevice([bytes(r)])])
    pad._dongle = True
    pad.poll()
    assert pad.command() == Command.idle()


def test_hid_input_two_fighters_and_missing_pad():
    p1, _ = make_pad([FakeDevice([ds4(face=CROSS)])])
    src = HidInput({1: p1})
    src.poll()
    assert src.command(1).punch and src.command(2) == Command.idle(connected=False)


def test_missing_hidapi_gives_a_clear_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "hid", None)  # makes `import hid` raise ImportError
    with pytest.raises(HidUnavailable, match="pip install hidapi"):
        enumerate_pads()
    with pytest.raises(HidUnavailable):
        HidPad.by_ids(0x054C, 0x05C4)
    HidPad(opener=FakeDevice, kind="ds4")  # injected devices never need the library


def test_enumerate_filters_and_dedupes(monkeypatch):
    class FakeHid:
        device = object

        @staticmethod
        def enumerate(vid, pid):
            assert vid == 0x054C
            return [
                {
                    "vendor_id": 0x054C,
                    "product_id": 0x09CC,
                    "path": b"/dev/hidraw3",
                    "serial_number": "aa",
                    "product_string": "Wireless Controller",
                },
                {
                    "vendor_id": 0x054C,
                    "product_id": 0x09CC,
                    "path": b"/dev/hidraw3",
                    "serial_number": "aa",
                    "product_string": "Wireless Controller",
                },
                {"vendor_id": 0x054C, "product_id": 0x0268, "path": b"/dev/hidraw4"},  # DualShock 3: not supported
                {
                    "vendor_id": 0x054C,
                    "product_id": 0x0CE6,
                    "path": b"/dev/hidraw5",
                    "serial_number": None,
                    "product_string": None,
                },
            ]

    monkeypatch.setitem(sys.modules, "hid", FakeHid)
    pads = enumerate_pads()
    assert [(p.path, p.kind, p.serial) for p in pads] == [
        (b"/dev/hidraw3", "ds4", "aa"),
        (b"/dev/hidraw5", "dualsense", ""),
    ]
