"""Headless rendering on an EGL standalone context (tests, screenshots, recording) and a dependency-free PNG writer."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import moderngl
import numpy as np

from fightdemo.render.camera import Camera, frame_fighters
from fightdemo.render.debug import DebugLines
from fightdemo.render.pose import FighterPose
from fightdemo.render.renderer import Renderer


def create_context() -> moderngl.Context:
    """A standalone OpenGL 3.3+ context through EGL (no display needed; Mesa llvmpipe on a CPU-only machine)."""
    return moderngl.create_standalone_context(backend="egl", require=330)


def all_joint_positions(fighters: Sequence[FighterPose]) -> np.ndarray:
    return np.concatenate([np.asarray(f.positions, float) for f in fighters])


def render_frames(
    poses_per_frame: Iterable[Sequence[FighterPose]],
    size: tuple[int, int] = (1280, 720),
    camera: Camera | None = None,
    follow: bool = True,
    fps: float = 30.0,
    samples: int | None = None,
    debug_per_frame: Iterable[DebugLines | None] | None = None,
    ctx: moderngl.Context | None = None,
) -> Iterator[np.ndarray]:
    """Render each frame's fighters and yield (H, W, 3) uint8 images.

    ``follow`` frames the fighters with the smooth-follow camera (snapped on the first frame); otherwise ``camera`` is
    fixed.
    """
    own = ctx is None
    ctx = ctx or create_context()
    try:
        renderer = Renderer(ctx, size, samples=samples)
        cam = camera or Camera()
        aspect = size[0] / size[1]
        debug_iter = iter(debug_per_frame) if debug_per_frame is not None else None
        first = True
        for fighters in poses_per_frame:
            if follow and fighters:
                cam = frame_fighters(cam, all_joint_positions(fighters), aspect, dt=None if first else 1.0 / fps)
            first = False
            renderer.draw(fighters, cam, next(debug_iter, None) if debug_iter else None)
            yield renderer.read_pixels()
    finally:
        if own:
            ctx.release()


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) or (H, W, 4) uint8 image (zlib + struct, no imaging library)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"expected (H, W, 3|4) uint8, got {img.shape}")
    h, w, c = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * c)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def save_png(path: str | Path, image: np.ndarray) -> None:
    Path(path).write_bytes(encode_png(image))
