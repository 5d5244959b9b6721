"""Where recorded frames go: an MP4 (or GIF) through imageio-ffmpeg's ffmpeg, or numbered PNG files in a folder."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Protocol

import numpy as np

from fightdemo.interrupt import deferred
from fightdemo.render.offscreen import save_png

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm")


class FrameWriter(Protocol):
    def write(self, image: np.ndarray) -> None: ...

    def close(self) -> None: ...


class PngFolder:
    """``frame_00000.png``, ``frame_00001.png``, ... in ``folder`` (created)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.count = 0

    def write(self, image: np.ndarray) -> None:
        with deferred():  # no half-written PNG on Ctrl-C
            save_png(self.folder / f"frame_{self.count:05d}.png", image)
            self.count += 1

    def close(self) -> None:
        pass


def ffmpeg_exe() -> str:
    """The ffmpeg binary imageio-ffmpeg ships (or finds); a clear error where the package is missing."""
    try:
        import imageio_ffmpeg
    except ImportError as e:
        raise RuntimeError(
            "writing video needs imageio-ffmpeg (pip install imageio-ffmpeg); or give --out a folder for PNG frames"
        ) from e
    return imageio_ffmpeg.get_ffmpeg_exe()


class Video:
    """H.264 MP4 (yuv420p, plays everywhere) of (H, W, 3) uint8 frames at ``fps``."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float, quality: float = 6.0) -> None:
        ffmpeg_exe()
        import imageio_ffmpeg

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.path = Path(path)
        self._gen = imageio_ffmpeg.write_frames(
            str(path),
            size,
            fps=fps,
            quality=quality,
            macro_block_size=2,
            codec="libx264",
            output_params=["-movflags", "+faststart"],
        )
        self._gen.send(None)
        self.count = 0
        self.closed = False

    def write(self, image: np.ndarray) -> None:
        # a signal inside imageio's generator would make it kill ffmpeg (an unplayable file); so it waits for the send
        with deferred():
            self._gen.send(np.ascontiguousarray(image, dtype=np.uint8))
            self.count += 1

    def close(self) -> None:
        self._gen.close()
        self.closed = True


def kept(writer: FrameWriter, out: str | Path) -> str:
    """What an interrupted recording leaves: a playable video of the frames so far, PNG frames, or nothing (an
    unfinished or empty video is removed)."""
    if isinstance(writer, Video):
        if writer.closed and writer.count:
            return f"a playable video of the {writer.count} frames so far: {out}"
        Path(out).unlink(missing_ok=True)
        return f"nothing ({out} was not finished and is removed)"
    return f"{getattr(writer, 'count', 0)} PNG frames in {out}"


def open_writer(out: str | Path, size: tuple[int, int], fps: float) -> FrameWriter:
    """A Video for a video file name (.mp4, .mkv, .mov, .webm), else a PngFolder (a path without one of those
    suffixes)."""
    out = Path(out)
    if out.suffix.lower() in VIDEO_SUFFIXES:
        return Video(out, size, fps)
    if out.suffix:
        raise ValueError(f"--out {out}: expected a video file ({', '.join(VIDEO_SUFFIXES)}) or a folder for PNG frames")
    return PngFolder(out)


def make_gif(
    video: str | Path,
    gif: str | Path,
    fps: float = 10,
    width: int = 400,
    start: float = 0.0,
    seconds: float | None = None,
    colors: int = 48,
    speed: float = 1.0,
) -> Path:
    """A palette-optimised GIF of (part of) ``video``, ``width`` pixels wide, for the README; ``speed`` > 1 plays it
    faster (a whole round in a small file)."""
    if speed <= 0:
        raise ValueError(f"GIF speed must be > 0, got {speed}")
    vf = (
        ("" if speed == 1.0 else f"setpts=PTS/{speed:g},")
        + f"fps={fps},scale={width}:-2:flags=lanczos,split[a][b];[a]palettegen=max_colors={colors}:stats_mode=diff[p];"
        "[b][p]paletteuse=dither=none:diff_mode=rectangle"
    )
    cmd = (
        [ffmpeg_exe(), "-y", "-loglevel", "error", "-ss", str(start)]
        + (["-t", str(seconds)] if seconds else [])
        + ["-i", str(video), "-vf", vf, str(gif)]
    )
    subprocess.run(cmd, check=True)
    return Path(gif)
