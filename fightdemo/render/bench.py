"""Render benchmark: two skinned fighters with shadows in a procedural animation, offscreen (EGL)."""

from __future__ import annotations

import time

import numpy as np

from fightdemo.render.camera import Camera, frame_fighters
from fightdemo.render.demo import two_fighters
from fightdemo.render.offscreen import all_joint_positions, create_context
from fightdemo.render.renderer import Renderer


def bench_render(frames: int = 120, size: tuple[int, int] = (1280, 720), samples: int | None = None, warmup: int = 10) -> dict:
    """Median / p95 wall milliseconds per frame and fps: camera framing, bone upload, shadow pass, main pass,
    MSAA resolve (when on) and ``ctx.finish()``; poses are computed outside the timed region."""
    ctx = create_context()
    try:
        r = Renderer(ctx, size, samples=samples)
        cam = Camera()
        aspect = size[0] / size[1]
        times, cpu = [], []
        for i in range(warmup + frames):
            fighters = two_fighters(t=i / 60.0, separation=1.6 + 0.6 * np.sin(i / 40.0))
            t0, c0 = time.perf_counter(), time.process_time()
            cam = frame_fighters(cam, all_joint_positions(fighters), aspect, dt=None if i == 0 else 1 / 60)
            r.draw(fighters, cam)
            ctx.finish()
            if i >= warmup:
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
        ms = np.array(times) * 1e3
        med = float(np.median(ms))
        return {
            "frames": frames, "size": list(size), "samples": r.samples, "triangles_per_fighter": r.n_triangles,
            "median_ms": round(med, 3), "p95_ms": round(float(np.percentile(ms, 95)), 3), "fps": round(1000.0 / med, 1),
            "cpu_ms": round(float(np.median(cpu)) * 1e3, 3),  # process CPU time per frame, all llvmpipe threads
            "renderer": ctx.info.get("GL_RENDERER", "?"),
        }
    finally:
        ctx.release()
