"""Render benchmark: two skinned fighters with shadows in a procedural animation, offscreen (EGL).

Times the renderer's defaults and, interleaved frame by frame in the same run (so both see the same machine
load), the settings it had before they were tuned for llvmpipe: a 1024 shadow map, per-pixel lighting and the
8,680-triangle mannequin. Shader changes that are not settings (one-quad ground, cheaper grid and fog, the
tight shadow-receiver patch, fighters before the ground) apply to both.
"""

from __future__ import annotations

import time

import moderngl
import numpy as np

from fightdemo.render.camera import Camera, frame_fighters
from fightdemo.render.demo import two_fighters
from fightdemo.render.mannequin import build_mannequin
from fightdemo.render.offscreen import all_joint_positions, create_context
from fightdemo.render.renderer import Renderer


def previous_settings(ctx: moderngl.Context, size: tuple[int, int], samples: int | None) -> Renderer:
    """A renderer with the pre-tuning software defaults (1024 map, per-pixel lighting, full mesh)."""
    return Renderer(ctx, size, samples=samples, shadow_size=1024, vertex_lighting=False, mesh=build_mannequin())


def _summary(times: list[float], cpu: list[float]) -> dict:
    ms = np.array(times) * 1e3
    med = float(np.median(ms))
    return {
        "median_ms": round(med, 3),
        "p95_ms": round(float(np.percentile(ms, 95)), 3),
        "fps": round(1000.0 / med, 1),
        "cpu_ms": round(float(np.median(cpu)) * 1e3, 3),
    }  # process CPU time per frame, all llvmpipe threads


def bench_render(
    frames: int = 120,
    size: tuple[int, int] = (1280, 720),
    samples: int | None = None,
    warmup: int = 10,
    baseline: bool = True,
) -> dict:
    """Median / p95 wall milliseconds per frame and fps: camera framing, bone upload, shadow pass, main pass,
    MSAA resolve (when on) and ``ctx.finish()``; poses are computed outside the timed region.

    With ``baseline`` the previous settings are timed on the same frames, alternating, and ``speedup`` is their
    median time over the defaults'.
    """
    ctx = create_context()
    try:
        renderers = {"default": Renderer(ctx, size, samples=samples)}
        if baseline:
            renderers["previous"] = previous_settings(ctx, size, samples)
        cams = dict.fromkeys(renderers, Camera())
        aspect = size[0] / size[1]
        times: dict[str, list[float]] = {k: [] for k in renderers}
        cpu: dict[str, list[float]] = {k: [] for k in renderers}
        for i in range(warmup + frames):
            fighters = two_fighters(t=i / 60.0, separation=1.6 + 0.6 * np.sin(i / 40.0))
            for name, r in renderers.items():
                t0, c0 = time.perf_counter(), time.process_time()
                cams[name] = frame_fighters(
                    cams[name], all_joint_positions(fighters), aspect, dt=None if i == 0 else 1 / 60
                )
                r.draw(fighters, cams[name])
                ctx.finish()
                if i >= warmup:
                    times[name].append(time.perf_counter() - t0)
                    cpu[name].append(time.process_time() - c0)
        r = renderers["default"]
        out = {
            "frames": frames,
            "size": list(size),
            "samples": r.samples,
            "triangles_per_fighter": r.n_triangles,
            "shadow_size": r.shadow_size,
            "vertex_lighting": r.vertex_lighting,
            **_summary(times["default"], cpu["default"]),
            "renderer": ctx.info.get("GL_RENDERER", "?"),
        }
        if baseline:
            prev = _summary(times["previous"], cpu["previous"])
            out["previous"] = {
                **prev,
                "triangles_per_fighter": renderers["previous"].n_triangles,
                "shadow_size": renderers["previous"].shadow_size,
                "vertex_lighting": renderers["previous"].vertex_lighting,
            }
            out["speedup"] = round(prev["median_ms"] / out["median_ms"], 2)
        return out
    finally:
        ctx.release()


def format_render(rr: dict) -> str:
    """One or two lines for ``fightdemo bench``."""
    lines = [
        f"render two skinned fighters {rr['size'][0]}x{rr['size'][1]} ({rr['renderer']}): median "
        f"{rr['median_ms']:.2f} ms "
        f"(CPU {rr['cpu_ms']:.2f} ms, all threads), p95 {rr['p95_ms']:.2f} ms, {rr['fps']:.1f} fps, "
        f"{rr['fps'] / 60:.2f}x the 60 fps budget"
        f" [{rr['triangles_per_fighter']} tris/fighter, shadow map {rr['shadow_size']}, MSAA {rr['samples'] or 'off'}, "
        f"{'vertex' if rr['vertex_lighting'] else 'pixel'} lighting]"
    ]
    if "previous" in rr:
        p = rr["previous"]
        lines.append(
            f"  previous settings, same run [{p['triangles_per_fighter']} tris/fighter, shadow map "
            f"{p['shadow_size']}, pixel lighting]: "
            f"median {p['median_ms']:.2f} ms (CPU {p['cpu_ms']:.2f} ms), {p['fps']:.1f} fps; defaults are "
            f"{rr['speedup']:.2f}x faster"
        )
    return "\n".join(lines)
