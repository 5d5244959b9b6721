"""``fightdemo record``: play an input script through the game's :class:`Session` (the same 30 Hz ``sim.step``,
masks and hot reload as the window), render every frame offscreen (EGL) and write an MP4 or PNG frames.
The camera stays side-on to the line between the fighters (a fighting-game view) and frames both. At ``fps``
above 30 the frames between steps are interpolated exactly as the window does (positions lerp, rotations slerp)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import moderngl
import numpy as np

from fightdemo import interrupt
from fightdemo.app.overlays import Overlays, build_overlays
from fightdemo.app.session import Session
from fightdemo.app.writers import kept, open_writer
from fightdemo.game.models import Models
from fightdemo.input.script import ScriptInput
from fightdemo.render.camera import Camera, follow_side_on, frame_fighters, side_on_yaw
from fightdemo.render.gltf import Character
from fightdemo.render.interpolate import interpolate_poses
from fightdemo.render.offscreen import all_joint_positions, create_context
from fightdemo.render.renderer import Renderer
from fightdemo.skeleton import CANONICAL

SIM_FPS = 30


def opening_camera(fighters: list, pitch: float = 0.22) -> Camera:
    """Side-on view of the line between the first two fighters (a fighting-game view), a little from above."""
    if len(fighters) < 2:
        return Camera(pitch=pitch)
    a, b = (fighters[k].character.positions[CANONICAL.index("Hips")] for k in (0, 1))
    return Camera(yaw=side_on_yaw(a, b), pitch=pitch)


def character_renderer(
    ctx: moderngl.Context, size: tuple[int, int], character: Character | None = None, samples: int | None = None
) -> Renderer:
    """The renderer with the procedural mannequin, or with a loaded glTF character."""
    if character is None:
        return Renderer(ctx, size, samples=samples)
    return Renderer(ctx, size, samples=samples, mesh=character.mesh, inverse_bind=character.inverse_bind)


def record(
    script: str | Path,
    out: str | Path,
    models: Models,
    frames: int | None = None,
    size: tuple[int, int] = (960, 540),
    fps: int = 30,
    overlays: Overlays | None = None,
    samples: int | None = None,
    seed: int = 0,
    progress: bool = True,
    character: Character | None = None,
) -> dict:
    """Simulate ``frames`` 30 Hz steps of ``script`` (default: its length) and write ``frames * fps / 30`` images to
    ``out``."""
    if fps % SIM_FPS:
        raise ValueError(f"--fps must be a multiple of {SIM_FPS} (got {fps})")
    sub = fps // SIM_FPS
    src = ScriptInput(script)
    n = 2 if 2 in src.fighters() else 1
    session = Session.start(models, n, seed, overlays or Overlays())
    steps = frames or src.frames
    ctx = create_context()
    writer = open_writer(out, size, fps)
    interrupt.keep(lambda: kept(writer, out))
    t_sim = t_render = 0.0
    reported = ""
    try:
        renderer = character_renderer(ctx, size, character, samples)
        cam = opening_camera(session.fighters)
        cam = frame_fighters(cam, all_joint_positions(session.current), size[0] / size[1])
        for frame in range(steps):
            src.poll()
            info = session.advance([src.command(k + 1, frame) for k in range(n)])
            t_sim += session.step_ms / 1e3
            if session.panel.message.startswith("not reloaded") and session.panel.message != reported:
                reported = session.panel.message
                print(f"layer masks {reported}", file=sys.stderr)
            ov = session.overlays
            debug = build_overlays(ov, session.fighters, info, session.views, models, cam.yaw) if ov.any() else None
            t0 = time.perf_counter()
            for k in range(1, sub + 1):
                poses = interpolate_poses(session.previous, session.current, k / sub) if sub > 1 else session.current
                if len(poses) >= 2:
                    cam = follow_side_on(cam, poses[0].positions[0], poses[1].positions[0], dt=1.0 / fps)
                cam = frame_fighters(cam, all_joint_positions(poses), size[0] / size[1], dt=1.0 / fps)
                renderer.draw(poses, cam, debug)
                writer.write(renderer.read_pixels())
            t_render += time.perf_counter() - t0
            if progress and (frame % 30 == 0 or frame == steps - 1):
                print(f"\rrecording {out}: step {frame + 1}/{steps}", end="", file=sys.stderr, flush=True)
    finally:
        writer.close()
        ctx.release()
        if progress:
            print(file=sys.stderr)
    fighters = session.fighters
    images = steps * sub
    finite = all(np.isfinite(f.character.positions).all() for f in fighters)
    return {
        "out": str(out),
        "steps": steps,
        "images": images,
        "fps": fps,
        "seconds": round(images / fps, 2),
        "size": list(size),
        "sim_ms_per_step": round(1e3 * t_sim / max(steps, 1), 2),
        "render_ms_per_image": round(1e3 * t_render / max(images, 1), 2),
        "finite": finite,
        "bytes": Path(out).stat().st_size if Path(out).is_file() else None,
    }
