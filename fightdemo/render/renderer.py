"""Draw two skinned fighters on a lit, grid-lined ground with a shadow-mapped directional light.

Works on any moderngl context: an EGL standalone one (tests, recording) or a window's. The scene is
drawn into an offscreen framebuffer (multisampled where that is cheap), then resolved into ``output``;
``present()`` copies that to a window's framebuffer and ``read_pixels()`` returns it as an image.

Passes per frame: shadow map (fighters, coarse mesh) -> ground (lit, grid, fog) -> ground shadow
receiver (a patch over the shadow map's footprint, multiplicative) -> fighters -> debug lines -> resolve.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import moderngl
import numpy as np

from fightdemo.render import shaders
from fightdemo.render.camera import Camera, look_at, orthographic
from fightdemo.render.debug import DebugLines
from fightdemo.render.mannequin import MannequinParams, Mesh, build_mannequin, inverse_bind_matrices
from fightdemo.render.pose import FighterPose
from fightdemo.render.skinning import skin_matrices

SHADOW_MESH = MannequinParams(segments=12, ring_step=0.05, cap_rings=3)


def srgb_to_linear(c: Sequence[float]) -> tuple[float, ...]:
    """Display colour to linear with the shaders' gamma 2.0 (they output ``sqrt``)."""
    return tuple(float(x) ** 2 for x in c)


def is_software(ctx: moderngl.Context) -> bool:
    """True on CPU rasterisers (Mesa llvmpipe/softpipe, SwiftShader), where MSAA and wide PCF cost too much."""
    name = ctx.info.get("GL_RENDERER", "").lower()
    return any(k in name for k in ("llvmpipe", "softpipe", "swrast", "swiftshader"))


@dataclass
class Lighting:
    """Scene colours (display sRGB, 0..1) and the light direction (towards the light, world space)."""

    light_dir: tuple[float, float, float] = (0.55, 1.0, 0.35)
    light_color: tuple[float, float, float] = (1.0, 0.96, 0.88)
    light_intensity: float = 0.85
    sky_color: tuple[float, float, float] = (0.60, 0.64, 0.68)  # background and fog
    ambient_sky: tuple[float, float, float] = (0.52, 0.56, 0.62)
    ambient_ground: tuple[float, float, float] = (0.36, 0.33, 0.30)
    ground_albedo: tuple[float, float, float] = (0.62, 0.60, 0.56)
    grid_color: tuple[float, float, float] = (0.40, 0.39, 0.37)
    shadow_strength: float = 1.0
    fog_distance: float = 45.0

    def direction(self) -> np.ndarray:
        d = np.asarray(self.light_dir, float)
        return d / np.linalg.norm(d)


@dataclass(frozen=True)
class ShadowFit:
    view_proj: np.ndarray  # (4, 4) light clip from world
    ground_patch: np.ndarray  # (4, 3) corners on y = 0 of the map's footprint (where ground shadows can fall)


def fit_shadow(points: np.ndarray, light_dir: np.ndarray, shadow_size: int, pad: float = 0.35) -> ShadowFit:
    """Orthographic light frustum around ``points`` (all fighters' joints), square, snapped to texels against shimmer."""
    pts = np.asarray(points, float).reshape(-1, 3)
    d = light_dir / np.linalg.norm(light_dir)
    center = (pts.min(0) + pts.max(0)) / 2
    view = look_at(center + d * 30.0, center, up=np.array([0.0, 0.0, -1.0]) if abs(d[1]) > 0.99 else None)
    ls = pts @ view[:3, :3].T + view[:3, 3]
    lo, hi = ls[:, :2].min(0) - pad, ls[:, :2].max(0) + pad
    half = float(np.ceil((hi - lo).max() / 2 / 0.25) * 0.25)  # steps of 0.25 m keep the texel size stable
    texel = 2 * half / shadow_size
    mid = np.round((lo + hi) / 2 / texel) * texel
    proj = orthographic(mid[0] - half, mid[0] + half, mid[1] - half, mid[1] + half, 1.0, 80.0)
    inv = np.linalg.inv(view)
    corners = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        w = inv[:3, :3] @ np.array([mid[0] + sx * half, mid[1] + sy * half, -30.0]) + inv[:3, 3]
        corners.append(w - d * (w[1] / d[1]) if d[1] > 1e-6 else w * np.array([1.0, 0.0, 1.0]))
    return ShadowFit(proj @ view, np.array(corners))


def ground_grid(extent: float, n: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangle indices of an n x n subdivided square on y = 0 (upward facing)."""
    xs = np.linspace(-extent, extent, n + 1)
    gx, gz = np.meshgrid(xs, xs)
    verts = np.stack([gx, np.zeros_like(gx), gz], -1).reshape(-1, 3)
    a = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    idx = np.stack([a, a + n + 1, a + 1, a + 1, a + n + 1, a + n + 2], 1).reshape(-1, 3)
    return verts.astype(np.float32), idx.astype(np.uint32)


def _mat(m: np.ndarray) -> bytes:
    """Row-major numpy (..., 4, 4) -> column-major float32 bytes for GLSL."""
    return np.ascontiguousarray(np.swapaxes(m, -1, -2), dtype=np.float32).tobytes()


def _set(prog: moderngl.Program, **values: object) -> None:
    """Set uniforms by name; 4x4 numpy arrays are written as matrices; names the compiler dropped are skipped."""
    for k, v in values.items():
        if k not in prog:
            continue
        if isinstance(v, np.ndarray) and v.shape[-2:] == (4, 4):
            prog[k].write(_mat(v))
        else:
            prog[k].value = tuple(float(x) for x in v) if isinstance(v, np.ndarray | tuple | list) else v


class Renderer:
    """Renders fighters, ground, shadows and debug lines into an offscreen framebuffer of ``size`` (W, H).

    ``samples``, ``shadow_size`` and ``shadow_taps`` default by rasteriser: on a GPU 4x MSAA, a 2048 map and 4 PCF
    taps; on llvmpipe no MSAA, a 1024 map and one bilinear compare tap (2x2 PCF), to hold 60 fps at 1280x720.
    The shadow pass draws a coarser mesh with the same skinning (``shadow_mesh``).
    """

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int] = (1280, 720), samples: int | None = None, shadow_size: int | None = None,
                 shadow_taps: int | None = None, mesh: Mesh | None = None, lighting: Lighting | None = None, ground_extent: float = 60.0) -> None:
        self.ctx = ctx
        soft = is_software(ctx)
        self.lighting = lighting or Lighting()
        self.mesh = mesh or build_mannequin()
        self.shadow_mesh = build_mannequin(params=SHADOW_MESH) if mesh is None else mesh
        self.inverse_bind = inverse_bind_matrices()
        self.shadow_size = shadow_size or (1024 if soft else 2048)
        self.shadow_taps = shadow_taps or (1 if soft else 4)
        defines = {"SHADOW_TAPS": self.shadow_taps}
        self.p_fighter = shaders.program(ctx, "skinned.vert", "fighter.frag", defines=defines)
        self.p_shadow = shaders.program(ctx, "shadow.vert", "shadow.frag")
        self.p_ground = shaders.program(ctx, "ground.vert", "ground.frag")
        self.p_receiver = shaders.program(ctx, "ground_shadow.vert", "ground_shadow.frag", defines=defines)
        self.p_lines = shaders.program(ctx, "lines.vert", "lines.frag")
        self.vao_fighter = self._skinned_vao(self.p_fighter, self.mesh, normals=True)
        self.vao_shadow = self._skinned_vao(self.p_shadow, self.shadow_mesh, normals=False)
        verts, idx = ground_grid(ground_extent)
        self.vao_ground = ctx.vertex_array(self.p_ground, [(ctx.buffer(verts.tobytes()), "3f", "in_position")],
                                           index_buffer=ctx.buffer(idx.tobytes()), index_element_size=4)
        self._patch_buf = ctx.buffer(reserve=4 * 3 * 4, dynamic=True)
        self.vao_receiver = ctx.vertex_array(self.p_receiver, [(self._patch_buf, "3f", "in_position")])
        self.shadow_map = ctx.depth_texture((self.shadow_size, self.shadow_size))
        self.shadow_map.compare_func = "<="
        self.shadow_map.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_map.repeat_x = self.shadow_map.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_map)
        self._line_buf = ctx.buffer(reserve=7 * 4 * 1024, dynamic=True)
        self._line_vao = ctx.vertex_array(self.p_lines, [(self._line_buf, "3f 4f", "in_position", "in_color")])
        self._targets: list = []
        self.samples = -1
        self.size = (0, 0)
        self.resize(size, (0 if soft else 4) if samples is None else samples)

    def _skinned_vao(self, prog: moderngl.Program, mesh: Mesh, normals: bool) -> moderngl.VertexArray:
        ctx = self.ctx
        content = [(ctx.buffer(mesh.positions.astype("f4").tobytes()), "3f", "in_position")]
        if normals:
            content.append((ctx.buffer(mesh.normals.astype("f4").tobytes()), "3f", "in_normal"))
        content += [(ctx.buffer(mesh.joints.astype("u1").tobytes()), "4u1", "in_joints"), (ctx.buffer(mesh.weights.astype("f4").tobytes()), "4f", "in_weights")]
        return ctx.vertex_array(prog, content, index_buffer=ctx.buffer(mesh.indices.astype("u4").tobytes()), index_element_size=4)

    def resize(self, size: tuple[int, int], samples: int | None = None) -> None:
        """(Re)create the framebuffers for ``size``; ``samples`` is clamped to what the context supports (0 or 1 = off)."""
        samples = self.samples if samples is None else samples
        samples = min(int(samples), self.ctx.max_samples) if samples > 1 else 0
        size = (int(size[0]), int(size[1]))
        if size == self.size and samples == self.samples:
            return
        for obj in self._targets:
            obj.release()
        self.size, self.samples = size, samples
        ctx = self.ctx
        color, depth = ctx.renderbuffer(size), ctx.depth_renderbuffer(size)
        self.output = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        self._targets = [self.output, color, depth]
        self.scene_fbo = self.output
        if samples:
            color, depth = ctx.renderbuffer(size, samples=samples), ctx.depth_renderbuffer(size, samples=samples)
            self.scene_fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            self._targets += [self.scene_fbo, color, depth]

    @property
    def n_triangles(self) -> int:
        """Triangles of one fighter's display mesh."""
        return self.mesh.n_triangles

    def _lighting_uniforms(self, light_vp: np.ndarray, eye: np.ndarray) -> dict:
        L = self.lighting
        light = np.array(srgb_to_linear(L.light_color)) * L.light_intensity
        up_ndl = max(float(L.direction()[1]), 0.0)
        return dict(u_light_dir=L.direction(), u_light_color=light, u_sky_color=srgb_to_linear(L.ambient_sky),
                    u_ground_color=srgb_to_linear(L.ambient_ground), u_shadow_texel=1.0 / self.shadow_size, u_shadow_strength=L.shadow_strength,
                    u_light_view_proj=light_vp, u_eye=eye, u_shadow_map=0, u_ambient=srgb_to_linear(L.ambient_sky), u_direct=light * up_ndl)

    def draw(self, fighters: Sequence[FighterPose], camera: Camera, debug: DebugLines | None = None) -> None:
        """Render one frame into ``self.output`` (resolved)."""
        ctx, L = self.ctx, self.lighting
        bones = [_mat(skin_matrices(np.asarray(f.rotations, float), np.asarray(f.positions, float), self.inverse_bind)) for f in fighters]
        pts = np.concatenate([np.asarray(f.positions, float) for f in fighters]) if fighters else np.zeros((1, 3))
        fit = fit_shadow(pts, L.direction(), self.shadow_size)
        eye = camera.eye()
        view_proj = camera.view_projection(self.size[0] / self.size[1])
        shadows = L.shadow_strength > 0 and len(fighters) > 0
        lit = self._lighting_uniforms(fit.view_proj, eye)

        # shadow pass: fighters only (the ground receives); back faces into the map against acne
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.front_face = "ccw"
        if shadows:
            self.shadow_fbo.use()
            ctx.viewport = (0, 0, self.shadow_size, self.shadow_size)
            self.shadow_fbo.clear(depth=1.0)
            ctx.cull_face = "front"
            _set(self.p_shadow, u_light_view_proj=fit.view_proj)
            for b in bones:
                self.p_shadow["u_bones"].write(b)
                self.vao_shadow.render(moderngl.TRIANGLES)

        fbo = self.scene_fbo
        fbo.use()
        ctx.viewport = (0, 0, *self.size)
        fbo.clear(*L.sky_color, 1.0, depth=1.0)
        self.shadow_map.use(location=0)
        ctx.cull_face = "back"

        light = np.array(srgb_to_linear(L.light_color)) * L.light_intensity
        up_ndl = max(float(L.direction()[1]), 0.0)
        _set(self.p_ground, u_view_proj=view_proj, u_eye=eye, u_fog_distance=L.fog_distance, u_albedo=srgb_to_linear(L.ground_albedo),
             u_line_color=srgb_to_linear(L.grid_color), u_fog_color=srgb_to_linear(L.sky_color), u_lit=np.array(srgb_to_linear(L.ambient_sky)) + light * up_ndl)
        self.vao_ground.render(moderngl.TRIANGLES)

        if shadows:  # ground shadows: multiply the lit ground over the map's footprint only
            self._patch_buf.write(fit.ground_patch.astype("f4").tobytes())
            _set(self.p_receiver, u_view_proj=view_proj, **lit)
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.DST_COLOR, moderngl.ZERO
            self.vao_receiver.render(moderngl.TRIANGLE_FAN)
            ctx.disable(moderngl.BLEND)
            ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)

        _set(self.p_fighter, u_view_proj=view_proj, **lit)
        for f, b in zip(fighters, bones, strict=True):
            self.p_fighter["u_bones"].write(b)
            _set(self.p_fighter, u_color=srgb_to_linear(f.color))
            self.vao_fighter.render(moderngl.TRIANGLES)

        if debug is not None:
            self._draw_debug(debug, view_proj)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        if fbo is not self.output:
            ctx.copy_framebuffer(self.output, fbo)

    def _draw_debug(self, debug: DebugLines, view_proj: np.ndarray) -> None:
        lines, points = debug.vertex_arrays()
        if not len(lines) and not len(points):
            return
        ctx = self.ctx
        if debug.on_top:
            ctx.disable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        _set(self.p_lines, u_view_proj=view_proj, u_point_size=debug.point_size)
        data = np.concatenate([lines, points])
        if data.nbytes > self._line_buf.size:
            self._line_buf.orphan(2 * data.nbytes)
        self._line_buf.write(data.tobytes())
        if len(lines):
            self._line_vao.render(moderngl.LINES, vertices=len(lines))
        if len(points):
            self._line_vao.render(moderngl.POINTS, vertices=len(points), first=len(lines))
        ctx.disable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.enable(moderngl.DEPTH_TEST)

    def present(self, target: moderngl.Framebuffer | None = None) -> None:
        """Copy the last frame to ``target`` (default: the context's screen, e.g. a glfw window)."""
        self.ctx.copy_framebuffer(target or self.ctx.screen, self.output)

    def read_pixels(self) -> np.ndarray:
        """The last frame as an (H, W, 3) uint8 image, top row first."""
        w, h = self.size
        data = self.output.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1].copy()
