"""Fuzzing the binary readers: HID input reports of every length and content, and glTF/GLB characters (bytes
and any value in any field). They give valid data or their own error (ReportError, GltfError) naming the place."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fightdemo.input import hid
from fightdemo.input.hid import HidPad, ReportError, parse_report
from fightdemo.render.gltf import GltfError, load_character
from fightdemo.skeleton import CANONICAL
from tests.fuzzing import examples, field_mutated, mutated, parse_or_refuse
from tests.gltf_synth import write_glb

pytestmark = pytest.mark.fuzz

FRAMES = [("ds4", i, n) for i, n in hid._DS4_FRAMES] + [("dualsense", i, n) for i, n in hid._DS_FRAMES]


def check_state(s: hid.PadState) -> None:
    assert all(-1.0 <= v <= 1.0 for v in (*s.left, *s.right)) and 0.0 <= s.l2 <= 1.0 and 0.0 <= s.r2 <= 1.0
    assert s.dpad[0] in (-1, 0, 1) and s.dpad[1] in (-1, 0, 1)


@st.composite
def reports(draw) -> tuple[str, bytes | list[int], bool]:
    """Random bytes of any length, or a report framed right (id, length, a valid Bluetooth CRC) with random content,
    or a list of ints (some out of byte range)."""
    kind = draw(st.sampled_from(["ds4", "dualsense"]))
    how = draw(st.integers(0, 3))
    if how == 0:
        data = draw(st.binary(max_size=100))
    elif how == 3:
        return kind, draw(st.lists(st.integers(-300, 300), max_size=80)), draw(st.booleans())
    else:
        k, rid, n = draw(st.sampled_from(FRAMES))
        kind = k if how == 1 else kind
        data = bytes([rid]) + draw(st.binary(min_size=n - 1, max_size=n - 1))
        if n == 78 and draw(st.booleans()):
            data = data[:-4] + zlib.crc32(b"\xa1" + data[:-4]).to_bytes(4, "little")
    return kind, data, draw(st.booleans())


@settings(max_examples=examples(400))
@given(reports())
@example(("ds4", [1] + [256] * 63, True))  # out of byte range: bytes() raised a plain ValueError
@example(("dualsense", [], False))
def test_hid_report_any_content(case):
    kind, data, crc = case
    s = parse_or_refuse(lambda: parse_report(data, kind, check_crc=crc), ReportError, "", 4096)
    if s is not None:
        check_state(s)


class _Device:
    def __init__(self, script: list) -> None:
        self.script = script

    def read(self, size: int):
        if not self.script:
            return []
        item = self.script.pop(0)
        if isinstance(item, Exception):
            raise item
        return list(item)

    def close(self) -> None:
        pass


@settings(max_examples=examples(100))
@given(st.lists(st.one_of(st.binary(max_size=80), st.just(OSError("unplugged")), st.just(b"")), max_size=20))
def test_hid_pad_survives_any_stream(stream):
    now = [0.0]
    pad = HidPad(opener=lambda: _Device(list(stream)), kind="ds4", clock=lambda: now[0])
    for _ in range(len(stream) + 2):
        pad.poll(max_reads=2)  # never raises
        c = pad.command()
        assert all(-1.0 <= v <= 1.0 for v in (*c.move, *c.aim))
        now[0] += 0.1


# ---------------------------------------------------------------------------------------------- glTF


def _glb() -> tuple[bytes, dict, dict, bytes]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        bone_map, _ = write_glb(Path(d) / "c.glb")
        raw = (Path(d) / "c.glb").read_bytes()
    n_json = struct.unpack("<I", raw[12:16])[0]
    doc = json.loads(raw[20 : 20 + n_json])
    return raw, bone_map, doc, raw[20 + n_json + 8 :]


GLB, BONE_MAP, DOC, BIN = _glb()


def pack(doc: dict | bytes, bin_: bytes = BIN) -> bytes:
    """A GLB of ``doc`` (or of JSON text) and the binary chunk."""
    js = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
    js += b" " * ((-len(js)) % 4)
    head = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(bin_))
    return head + struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(bin_), 0x004E4942) + bin_


def check_character(c, size: int) -> None:
    m = c.mesh
    n = len(m.positions)
    assert m.normals.shape == m.positions.shape == (n, 3) and m.joints.shape == m.weights.shape
    assert m.indices.size % 3 == 0 and (m.indices.size == 0 or int(m.indices.max()) < n)
    assert int(m.joints.max(initial=0)) < len(CANONICAL.names) and c.inverse_bind.shape == (len(CANONICAL.names), 4, 4)
    out = sum(a.nbytes for a in (m.positions, m.normals, m.joints, m.weights, m.indices))
    assert out <= 16 * size + (1 << 20)


@settings(max_examples=examples(150))
@given(mutated([GLB], max_mutations=3))
@example(GLB[:15])  # a header cut short: struct.error before
@example(GLB[:12] + struct.pack("<II", 4, 0x4E4F534A) + b"[1,]")  # JSON that does not parse
@example(pack(json.dumps(DOC).replace('"scene": 0', '"scene": ' + "9" * 5000).encode()))  # over int()'s digits
def test_glb_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz.glb"
    path.write_bytes(data)
    c = parse_or_refuse(lambda: load_character(path, BONE_MAP), GltfError, str(path), len(data))
    if c is not None:
        check_character(c, len(data))


@settings(max_examples=examples(150))
@given(field_mutated(DOC, max_mutations=2))
@example({**DOC, "accessors": [{**DOC["accessors"][0], "count": 10**12}] + DOC["accessors"][1:]})
@example({**DOC, "accessors": [{"componentType": 5126, "count": 10**8, "type": "MAT4"}] + DOC["accessors"][1:]})
@example({**DOC, "skins": [{**DOC["skins"][0], "joints": [10**6]}]})
@example({**DOC, "buffers": [{"uri": "/dev/zero"}]})  # a device file: read forever
@example({**DOC, "nodes": [{**DOC["nodes"][0], "translation": [10**400, 0, 0]}] + DOC["nodes"][1:]})  # OverflowError
def test_gltf_any_values(tmp_path_factory, doc):
    path = tmp_path_factory.getbasetemp() / "fuzz_fields.glb"
    data = pack(doc)
    path.write_bytes(data)
    c = parse_or_refuse(lambda: load_character(path, BONE_MAP), GltfError, str(path), len(data))
    if c is not None:
        check_character(c, len(data))
    assert np.isfinite(c.scale) if c is not None else True
