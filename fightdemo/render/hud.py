"""The player HUD drawn in pixels: health bars, round markers, timer, names, combo counters, banners and menus.

:class:`PlayerHud` is plain data (the app builds it from the match); :func:`hud_rects` lays it out as coloured
rectangles for a screen size, and :class:`HudRenderer` draws them with one small shader into whatever framebuffer is
bound (the window's screen or the offscreen renderer's output), so the window and the recorder show the same HUD.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from fightdemo.render import shaders
from fightdemo.render.font import GLYPH_H, text_cells, text_width

BACK = (0.08, 0.08, 0.1, 0.75)
HEALTH = (0.98, 0.82, 0.18, 1.0)
LOST = (0.75, 0.12, 0.1, 0.9)  # the stretch of bar a recent hit took
FRAME = (0.95, 0.95, 0.95, 0.9)
TEXT = (1.0, 1.0, 1.0, 1.0)
BANNER = (1.0, 0.86, 0.25, 1.0)
SHADOW = (0.0, 0.0, 0.0, 0.6)
WON = (1.0, 0.3, 0.2, 1.0)
COMBO = (1.0, 0.55, 0.15, 1.0)
MENU_BACK = (0.02, 0.02, 0.05, 0.72)
SELECTED = (1.0, 0.86, 0.25, 1.0)


@dataclass(frozen=True)
class PlayerHud:
    """What the player HUD shows this frame; health and the lost stretch as fractions of full health."""

    names: tuple[str, str] = ("PLAYER 1", "PLAYER 2")
    health: tuple[float, float] = (1.0, 1.0)
    lost: tuple[float, float] = (1.0, 1.0)  # where each bar's red stretch ends (drains to the health after a hit)
    wins: tuple[int, int] = (0, 0)
    wins_needed: int = 2
    timer: int | None = None
    banner: str = ""
    caption: str = ""  # a smaller line under the banner
    combo: tuple[int, int] = (0, 0)
    menu_title: str = ""
    menu: tuple[str, ...] = ()
    selected: int = 0


def _rect(x0: float, y0: float, x1: float, y1: float, color: tuple) -> np.ndarray:
    return np.array([[x0, y0, x1, y1, *color]], float)


def _text(text: str, x: float, y: float, scale: float, color: tuple, shadow: bool = True) -> list[np.ndarray]:
    cells = text_cells(text, x, y, scale)
    out = []
    if shadow and len(cells):
        s = max(scale * 0.35, 1.0)
        out.append(np.concatenate([cells + s, np.tile(SHADOW, (len(cells), 1))], axis=1))
    if len(cells):
        out.append(np.concatenate([cells, np.tile(color, (len(cells), 1))], axis=1))
    return out


def _centred(text: str, cx: float, y: float, scale: float, color: tuple, width: float) -> list[np.ndarray]:
    scale = min(scale, 0.92 * width / max(text_width(text, 1.0), 1.0))
    return _text(text, cx - text_width(text, scale) / 2, y, scale, color)


def hud_rects(h: PlayerHud, size: tuple[int, int]) -> np.ndarray:
    """(N, 8) rectangles x0, y0, x1, y1 (pixels, y down), r, g, b, a (sRGB), back to front."""
    w, ht = float(size[0]), float(size[1])
    u = ht / 720.0  # layout unit: 1 pixel at 720 lines
    parts: list[np.ndarray] = []
    bar_w, bar_h, top, edge = 0.38 * w, 26 * u, 30 * u, 0.04 * w
    for k in (0, 1):
        x0 = edge if k == 0 else w - edge - bar_w
        parts.append(_rect(x0 - 2 * u, top - 2 * u, x0 + bar_w + 2 * u, top + bar_h + 2 * u, FRAME))
        parts.append(_rect(x0, top, x0 + bar_w, top + bar_h, BACK))
        hp, lost = (min(max(v, 0.0), 1.0) for v in (h.health[k], max(h.lost[k], h.health[k])))
        # fighter 1's bar drains towards the left edge, fighter 2's towards the right (both from the middle)
        for frac, color in ((lost, LOST), (hp, HEALTH)):
            if frac > 0:
                a, b = (x0, x0 + bar_w * frac) if k == 0 else (x0 + bar_w * (1 - frac), x0 + bar_w)
                parts.append(_rect(a, top, b, top + bar_h, color))
        name_y = top + bar_h + 10 * u
        name_s = 3 * u
        nx = x0 if k == 0 else x0 + bar_w - text_width(h.names[k], name_s)
        parts += _text(h.names[k], nx, name_y, name_s, TEXT)
        for i in range(h.wins_needed):  # round markers, next to the timer
            size_m = 14 * u
            mx = (x0 + bar_w - (i + 1) * (size_m + 6 * u)) if k == 0 else (x0 + i * (size_m + 6 * u) + 6 * u)
            my = name_y
            parts.append(_rect(mx, my, mx + size_m, my + size_m, FRAME))
            inner = WON if i < h.wins[k] else BACK
            parts.append(_rect(mx + 2 * u, my + 2 * u, mx + size_m - 2 * u, my + size_m - 2 * u, inner))
        if h.combo[k] >= 2:
            label = f"{h.combo[k]} HITS"
            cs = 4 * u
            cx = x0 if k == 0 else x0 + bar_w - text_width(label, cs)
            parts += _text(label, cx, name_y + 34 * u, cs, COMBO)
    if h.timer is not None:
        t = f"{max(h.timer, 0):02d}"
        ts = 6 * u
        parts += _text(t, w / 2 - text_width(t, ts) / 2, top - 4 * u, ts, TEXT)
    if h.menu:
        mw, row = 0.42 * w, 48 * u
        mh = (len(h.menu) + (2 if h.menu_title else 1)) * row
        my = ht / 2 - mh / 2
        parts.append(_rect(w / 2 - mw / 2, my, w / 2 + mw / 2, my + mh, MENU_BACK))
        y = my + row / 2
        if h.menu_title:
            parts += _centred(h.menu_title, w / 2, y, 6 * u, BANNER, mw)
            y += row
        for i, item in enumerate(h.menu):
            label = f"> {item} <" if i == h.selected else item
            parts += _centred(label, w / 2, y + 8 * u, 4 * u, SELECTED if i == h.selected else TEXT, mw)
            y += row
    elif h.banner:
        bs = 10 * u
        parts += _centred(h.banner, w / 2, ht * 0.36, bs, BANNER, w)
    if h.caption:
        parts += _centred(h.caption, w / 2, ht * 0.36 + (GLYPH_H * 10 + 24) * u, 4 * u, TEXT, w)
    return np.concatenate(parts) if parts else np.zeros((0, 8))


def rect_vertices(rects: np.ndarray) -> np.ndarray:
    """(6 N, 6) float32 triangle vertices (x, y, r, g, b, a) of (N, 8) rectangles."""
    r = np.asarray(rects, np.float32)
    x0, y0, x1, y1, col = r[:, 0], r[:, 1], r[:, 2], r[:, 3], r[:, 4:8]
    xs = np.stack([x0, x1, x1, x0, x1, x0], axis=1)
    ys = np.stack([y0, y0, y1, y0, y1, y1], axis=1)
    return np.concatenate([np.stack([xs, ys], axis=2), np.repeat(col[:, None], 6, axis=1)], axis=2).reshape(-1, 6)


class HudRenderer:
    """Draws :func:`hud_rects` into the bound framebuffer, alpha-blended, without depth test."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = shaders.program(ctx, "hud.vert", "hud.frag")
        self.buffer = ctx.buffer(reserve=6 * 6 * 4 * 4096, dynamic=True)
        self.vao = ctx.vertex_array(self.program, [(self.buffer, "2f 4f", "in_position", "in_color")])

    def draw(self, hud: PlayerHud, size: tuple[int, int], target: moderngl.Framebuffer | None = None) -> None:
        verts = rect_vertices(hud_rects(hud, size))
        if not len(verts):
            return
        if target is not None:
            target.use()
        ctx = self.ctx
        if verts.nbytes > self.buffer.size:
            self.buffer.orphan(2 * verts.nbytes)
        self.buffer.write(verts.tobytes())
        self.program["u_size"].value = (float(size[0]), float(size[1]))
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.vao.render(moderngl.TRIANGLES, vertices=len(verts))
        ctx.disable(moderngl.BLEND)
