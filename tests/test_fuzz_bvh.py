"""Fuzzing the BVH reader and the import of one file: any bytes give a valid clip or a BvhError naming the file."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fightdemo.mocap import bvh as B
from fightdemo.mocap.bvh import BvhError, read_bvh, write_bvh
from fightdemo.mocap.library import MAX_RESAMPLE, import_file
from tests.fuzzing import examples, mutated, parse_or_refuse
from tests.synthetic import canonical_bvh, walk_motion

pytestmark = pytest.mark.fuzz

TINY = b"""HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 10 20 30
1 90 0 5 0 0 11 21 31
2 90 0 10 0 0 12 22 32
"""


def _canonical(fps: float, seconds: float) -> bytes:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        write_bvh(Path(d) / "c.bvh", canonical_bvh(walk_motion(seconds, fps=fps)), precision=6)
        return (Path(d) / "c.bvh").read_bytes()


CANONICAL = _canonical(30.0, 0.2)
SEEDS = [TINY, TINY.replace(b"\n", b"\r\n"), TINY.replace(b"\t", b"  "), CANONICAL]


def check_clip(b: B.Bvh, size: int) -> None:
    """What a parsed clip must be: a consistent tree, finite values, bounded sizes."""
    j = len(b.names)
    assert 1 <= j <= B.MAX_JOINTS and len(b.parents) == len(b.channels) == j and b.offsets.shape == (j, 3)
    assert b.parents[0] == -1 and all(-1 <= p < k for k, p in enumerate(b.parents))
    assert all(len(set(c)) == len(c) <= 6 for c in b.channels)
    assert b.motion.shape == (b.frames, sum(len(c) for c in b.channels)) and 0 <= b.frames <= B.MAX_FRAMES
    assert np.isfinite(b.motion).all() and np.isfinite(b.offsets).all()
    assert B.MIN_FRAME_TIME <= b.frame_time <= B.MAX_FRAME_TIME
    assert b.motion.nbytes + b.offsets.nbytes <= 8 * size  # a value takes at least 2 bytes of text


@settings(max_examples=examples(200))
@given(mutated(SEEDS, max_mutations=4))
@example(TINY.replace(b"Frame Time: 0.0333333", b"Frame Time: 100"))
@example(TINY.replace(b"Frame Time: 0.0333333", b"Frame Time: 1e-12"))
@example(TINY.replace(b"Frames: 3", b"Frames: -1"))
@example(TINY.replace(b"CHANNELS 3", b"CHANNELS \xc2\xb2"))  # a digit str.isdigit() accepts and int() refuses
@example(TINY.replace(b"CHANNELS 3 Zrotation Yrotation", b"CHANNELS 3 Zrotation Zrotation"))
@example(TINY.replace(b"Frames: 3", b"Frames: 99999999999999999999"))
@example(TINY.replace(b"CHANNELS 3", b"CHANNELS " + b"9" * 5000))  # int() refuses over 4300 digits: ValueError
@example(TINY.replace(b"Frames: 3", b"Frames: " + b"9" * 5000))
def test_read_bvh_any_bytes(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz.bvh"
    path.write_bytes(data)
    b = parse_or_refuse(lambda: read_bvh(path), BvhError, str(path), len(data))
    if b is None:
        return
    check_clip(b, len(data))
    again = tmp_path_factory.getbasetemp() / "again.bvh"
    write_bvh(again, b)  # and what was read writes back and reads again the same
    b2 = read_bvh(again)
    assert b2.names == b.names and b2.parents == b.parents and b2.channels == b.channels
    np.testing.assert_allclose(b2.motion, b.motion, rtol=1e-9, atol=1e-9)


@settings(max_examples=examples(100))
@given(mutated([CANONICAL], max_mutations=3), st.sampled_from([0.0333333, 0.0083333, 0.1, 0.01]))
def test_import_file_any_bytes(tmp_path_factory, data, frame_time):
    data = data.replace(b"Frame Time: 0.03333333333", f"Frame Time: {frame_time}".encode())
    path = tmp_path_factory.getbasetemp() / "fuzz_walk.bvh"
    path.write_bytes(data)
    m = parse_or_refuse(lambda: import_file(path), BvhError, str(path), len(data))
    if m is None:
        return
    assert np.isfinite(m.rotations).all() and np.isfinite(m.hips).all()
    assert 2 <= m.frames <= MAX_RESAMPLE * m.info["source_frames"]
    np.testing.assert_allclose(np.linalg.norm(m.rotations, axis=-1), 1.0, atol=1e-6)


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        ((b"Frame Time: 0.0333333", b"Frame Time: 100"), "Frame Time 100 s is outside 0.001..1 s per frame"),
        ((b"Frame Time: 0.0333333", b"Frame Time: 1e-12"), "Frame Time 1e-12 s is outside 0.001..1 s per frame"),
        ((b"Frames: 3", b"Frames: -1"), "bad header value 'Frames: -1'"),
        ((b"CHANNELS 3", b"CHANNELS 9"), "9 channels, at most 6"),
        ((b"CHANNELS 3 Zrotation Yrotation", b"CHANNELS 3 Zrotation Zrotation"), "a channel appears twice"),
    ],
)
def test_bounds_refused_in_one_line(tmp_path, edit, says):
    path = tmp_path / "clip.bvh"
    path.write_bytes(TINY.replace(*edit))
    with pytest.raises(BvhError) as e:
        read_bvh(path)
    assert says in str(e.value) and str(e.value).startswith(f"{path}, line ") and "\n" not in str(e.value)


def test_resampling_more_than_10x_refused(tmp_path):
    path = tmp_path / "slow.bvh"
    path.write_bytes(CANONICAL.replace(b"Frame Time: 0.03333333333", b"Frame Time: 0.5"))
    with pytest.raises(BvhError, match=r"would resample 7 frames to 91 at 30 Hz, more than 10x"):
        import_file(path)
