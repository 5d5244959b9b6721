"""``fightdemo record``: play an input script through the game's :class:`Session` (the same 30 Hz ``sim.step``,
masks and hot reload as the window, and the match when rules are given), render every frame offscreen (EGL) with the
player HUD and write an MP4 or PNG frames. The fighting-game camera (:func:`fight_camera`) looks perpendicular to the
line between the fighters and frames both. At ``fps`` above 30 the frames between steps are interpolated exactly as
the window does (positions lerp, rotations slerp); the KO slow-down shows the steps after a KO over more images."""

from __future__ import annotations

import hashlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import moderngl
import numpy as np

from fightdemo import interrupt
from fightdemo.app.overlays import Overlays, build_overlays
from fightdemo.app.player_hud import next_lost, player_hud, spark_lines
from fightdemo.app.session import Session
from fightdemo.app.writers import kept, open_writer
from fightdemo.game.match import player_name, result_line, time_scale
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.input.script import ScriptInput
from fightdemo.render.camera import Camera, fight_camera, fighter_boxes, frame_fighters, side_on_yaw
from fightdemo.render.gltf import Character
from fightdemo.render.hud import HudRenderer
from fightdemo.render.interpolate import interpolate_poses
from fightdemo.render.offscreen import all_joint_positions, create_context
from fightdemo.render.pose import FighterPose
from fightdemo.render.renderer import Renderer
from fightdemo.skeleton import CANONICAL

SIM_FPS = 30


def opening_camera(fighters: list, pitch: float = 0.22) -> Camera:
    """Side-on view of the line between the first two fighters (a fighting-game view), a little from above."""
    if len(fighters) < 2:
        return Camera(pitch=pitch)
    a, b = (fighters[k].character.positions[CANONICAL.index("Hips")] for k in (0, 1))
    return Camera(yaw=side_on_yaw(a, b), pitch=pitch)


def follow_camera(cam: Camera, poses: Sequence[FighterPose], aspect: float, dt: float | None) -> Camera:
    """The fighting-game camera for two fighters' poses (``dt`` None snaps, fighter 1 on the left); one fighter is
    framed from where the camera is."""
    if len(poses) < 2:
        return frame_fighters(cam, all_joint_positions(poses), aspect, dt=dt)
    roots = np.array([np.asarray(p.positions[0], float) * (1.0, 0.0, 1.0) for p in poses[:2]])
    boxes = fighter_boxes([np.asarray(p.positions, float) for p in poses])
    return fight_camera(cam, roots, boxes, aspect, dt=dt)


def images_for_step(carry: float, per_step: int, scale: float) -> tuple[int, float]:
    """How many images show the next step at display time scale ``scale`` (1: real time; the KO slow-down is below
    1), and the fraction carried to the next step."""
    total = carry + per_step / scale
    n = int(total + 1e-9)
    return n, total - n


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
    seed: int | None = None,
    progress: bool = True,
    character: Character | None = None,
    rules: Rules | None = None,
    hud: bool = True,
    slowmo: bool = True,
    ai_levels: tuple[str, ...] = (),
) -> dict:
    """Simulate ``frames`` 30 Hz steps of ``script`` (default: its length, or until the match is over) and write
    ``frames * fps / 30`` images to ``out`` (more with the KO slow-down); ``rules`` plays the match as ``fightdemo run``
    does (the same motion hash) and ``hud`` draws the player HUD on it; ``ai_levels`` as ``fightdemo run
    --difficulty``."""
    if fps % SIM_FPS:
        raise ValueError(f"--fps must be a multiple of {SIM_FPS} (got {fps})")
    sub = fps // SIM_FPS
    src = ScriptInput(script)
    seed = seed if seed is not None else src.seed if src.seed is not None else 0
    n = 2 if 2 in src.fighters() or rules is not None else 1
    session = Session.start(models, n, seed, overlays or Overlays(), rules=rules)
    session.set_levels(ai_levels)
    steps = frames or src.frames
    ctx = create_context()
    writer = open_writer(out, size, fps)
    interrupt.keep(lambda: kept(writer, out))
    t_sim = t_render = 0.0
    reported = ""
    motion: list[list[np.ndarray]] = [[] for _ in session.fighters]
    images, carry, hashing = 0, 0.0, True
    lost = (1.0, 1.0)
    names = tuple(player_name(k + 1, ai=False) for k in range(2))
    try:
        renderer = character_renderer(ctx, size, character, samples)
        hud_renderer = HudRenderer(ctx) if hud and session.match is not None else None
        aspect = size[0] / size[1]
        cam = follow_camera(opening_camera(session.fighters), session.current, aspect, dt=None)
        for frame in range(steps):
            src.poll()
            commands = [src.command(k + 1, frame) for k in range(n)]
            if frame == 0 and session.match is not None:
                names = tuple(player_name(k + 1, ai=c.ai) for k, c in enumerate(commands))
            info = session.advance(commands)
            t_sim += session.step_ms / 1e3
            if hashing:  # the frames `fightdemo run` simulates: up to the one the match ends on
                for k, f in enumerate(session.fighters):
                    motion[k].append(f.character.positions.copy())
                hashing = session.match is None or not session.match.over
            if session.panel.message.startswith("not reloaded") and session.panel.message != reported:
                reported = session.panel.message
                print(f"layer masks {reported}", file=sys.stderr)
            ov = session.overlays
            debug = build_overlays(ov, session.fighters, info, session.views, models, cam.yaw) if ov.any() else None
            match = session.match
            if match is not None:
                debug = spark_lines(match, rules, debug)
                lost = next_lost(lost, tuple(h / rules.health for h in match.health))
            scale = time_scale(match, rules) if match is not None and slowmo else 1.0
            count, carry = images_for_step(carry, sub, scale)
            t0 = time.perf_counter()
            if session.restarted:  # a new round: the fighters are back on their marks, fighter 1 on the left
                cam = follow_camera(cam, session.current, aspect, dt=None)
            for k in range(1, count + 1):
                poses = (
                    interpolate_poses(session.previous, session.current, k / count) if count > 1 else session.current
                )
                cam = follow_camera(cam, poses, aspect, dt=scale / fps)
                renderer.draw(poses, cam, debug)
                if hud_renderer is not None:
                    hud_renderer.draw(player_hud(match, rules, names, lost), size, renderer.output)
                writer.write(renderer.read_pixels())
            images += count
            t_render += time.perf_counter() - t0
            if progress and (frame % 30 == 0 or frame == steps - 1):
                print(f"\rrecording {out}: step {frame + 1}/{steps}", end="", file=sys.stderr, flush=True)
            if session.match is not None and session.match.over and session.match.phase_frame >= SIM_FPS:
                steps = frame + 1  # a second of the result, then the recording ends
                break
    finally:
        writer.close()
        ctx.release()
        if progress:
            print(file=sys.stderr)
    fighters = session.fighters
    finite = all(np.isfinite(f.character.positions).all() for f in fighters)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for m in motion for p in m)).hexdigest()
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
        "motion_sha256": digest,
        "motion_frames": len(motion[0]),
        **({"result": result_line(session.match)} if session.match is not None else {}),
    }
