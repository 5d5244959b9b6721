"""Draw two skinned fighters on a lit, grid-lined ground with a shadow-mapped directional light.

Works on any moderngl context: an EGL standalone one (tests, recording) or a window's. The scene is
drawn into an offscreen framebuffer (multisampled where that is cheap), then resolved into ``output``;
``present()`` copies that to a window's framebuffer and ``read_pixels()`` returns it as an image.

Passes per frame: shadow map (fighters, coarse mesh) -> ground (lit, grid, fog) -> fighters -> ground shadow
receiver (a patch where the shadows fall, multiplicative, depth-tested) -> debug lines -> resolve. The ground
goes before the fighters and the shadow map is bound only after it: on llvmpipe the first draw that samples the
map waits for the map's rasterisation, and the ground's binning fills that wait (5 % faster per frame than drawing
the fighters first for the early depth test).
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
NEAR_GROUND = (
    7.0  # metres either side of the eye drawn without fog: there it would shift the colour by at most 3/255 (measured)
)
SOFTWARE_MESH = MannequinParams(
    segments=16, ring_step=0.04, cap_rings=4
)  # 5,344 triangles instead of 8,680: llvmpipe bins per triangle


def srgb_to_linear(c: Sequence[float]) -> tuple[float, ...]:
    """Display colour to linear with the shaders' gamma 2.0 (they output ``sqrt``)."""
    return tuple(float(x) ** 2 for x in c)


def is_software(ctx: moderngl.Context) -> bool:
    """True on CPU rasterisers (Mesa llvmpipe/softpipe, SwiftShader), where MSAA and wide PCF cost too much."""
    name = ctx.info.get("GL_RENDERER", "").lower()
    return any(k in name for k in ("llvmpipe", "softpipe", "swrast", "swiftshader"))


def to_display(linear: np.ndarray) -> np.ndarray:
    """Linear colour to display with the shaders' gamma 2.0 (``sqrt`` of the clamped value)."""
    return np.sqrt(np.clip(np.asarray(linear, float), 0.0, 1.0))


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
    ground_patch: np.ndarray  # (4, 3) corners on y = 0 of the rectangle where the points' ground shadows fall


def fit_shadow(points: np.ndarray, light_dir: np.ndarray, shadow_size: int, pad: float = 0.35) -> ShadowFit:
    """Orthographic light frustum around ``points`` (all fighters' joints), square, snapped to texels against
    shimmer."""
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
    return ShadowFit(proj @ view, ground_patch(pts, d, pad))


def ground_patch(points: np.ndarray, light_dir: np.ndarray, pad: float = 0.35) -> np.ndarray:
    """(4, 3) corners on y = 0 of the world-axis rectangle holding every point's shadow (projected along the light),
    padded.

    The shadow receiver only shades this patch, which is a fraction of the shadow map's ground footprint.
    """
    d = light_dir / np.linalg.norm(light_dir)
    pts = np.asarray(points, float).reshape(-1, 3)
    y = np.maximum(pts[:, 1:2], 0.0)
    ground = pts[:, [0, 2]] - d[[0, 2]] * (
        y / max(d[1], 0.05)
    )  # where each point's shadow falls (and the point's foot)
    xz = np.concatenate([ground, pts[:, [0, 2]]])
    lo, hi = xz.min(0) - pad, xz.max(0) + pad
    return np.array([[lo[0], 0.0, lo[1]], [lo[0], 0.0, hi[1]], [hi[0], 0.0, hi[1]], [hi[0], 0.0, lo[1]]])


def _grid(xs: np.ndarray, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    gx, gz = np.meshgrid(xs, zs)
    verts = np.stack([gx, np.zeros_like(gx), gz], -1).reshape(-1, 3)
    nx, nz = len(xs) - 1, len(zs) - 1
    a = (np.arange(nz)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    idx = np.stack([a, a + nx + 1, a + 1, a + 1, a + nx + 1, a + nx + 2], 1).reshape(-1, 3)
    return verts.astype(np.float32), idx.astype(np.uint32)


def ground_split(eye: np.ndarray, extent: float, near: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground square cut 3 x 3 around the eye: vertices (16, 3), the near square's triangles (2, 3) and the
    outer ring's (16, 3). The near square (``near`` metres either side of the eye) needs no fog; every edge is
    shared whole by its neighbours, so the cut leaves no T-junction cracks."""
    x0, x1 = np.clip([eye[0] - near, eye[0] + near], -extent, extent)
    z0, z1 = np.clip([eye[2] - near, eye[2] + near], -extent, extent)
    verts, idx = _grid(np.array([-extent, x0, x1, extent]), np.array([-extent, z0, z1, extent]))
    centre = np.zeros(len(idx) // 2, bool)
    centre[4] = True  # quad (row 1, column 1) of the 3 x 3
    tri_centre = np.repeat(centre, 2)
    return verts, idx[tri_centre], idx[~tri_centre]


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

    ``samples``, ``shadow_size``, ``shadow_taps`` and the mesh default by rasteriser: on a GPU 4x MSAA, a 2048 map,
    4 PCF taps, per-pixel lighting and the 8,680-triangle mannequin; on llvmpipe no MSAA, a 512 map (the map is fitted
    to the fighters: 9-11 mm texels 1.6-2.2 m apart), one bilinear compare tap (2x2 PCF), per-vertex lighting and
    self-shadowing
    (``vertex_lighting``; ground shadows stay per pixel) and a 5,344-triangle mannequin, to hold 60 fps at 1280x720.
    The shadow pass draws a coarser mesh with the same skinning (``shadow_mesh``).
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        size: tuple[int, int] = (1280, 720),
        samples: int | None = None,
        shadow_size: int | None = None,
        shadow_taps: int | None = None,
        mesh: Mesh | None = None,
        lighting: Lighting | None = None,
        ground_extent: float = 60.0,
        vertex_lighting: bool | None = None,
        inverse_bind: np.ndarray | None = None,
    ) -> None:
        self.ctx = ctx
        soft = is_software(ctx)
        self.lighting = lighting or Lighting()
        self.mesh = mesh or build_mannequin(params=SOFTWARE_MESH if soft else MannequinParams())
        self.shadow_mesh = build_mannequin(params=SHADOW_MESH) if mesh is None else mesh
        self.inverse_bind = (
            inverse_bind_matrices() if inverse_bind is None else np.asarray(inverse_bind, float)
        )  # a glTF character's binding
        self.shadow_size = shadow_size or (512 if soft else 2048)
        self.shadow_taps = shadow_taps or (1 if soft else 4)
        self.vertex_lighting = soft if vertex_lighting is None else vertex_lighting
        defines = {"SHADOW_TAPS": self.shadow_taps}
        fighter_defines = {**defines, "VERTEX_LIGHTING": 1} if self.vertex_lighting else defines
        self.p_fighter = shaders.program(ctx, "skinned.vert", "fighter.frag", defines=fighter_defines)
        self.p_shadow = shaders.program(ctx, "shadow.vert", "shadow.frag")
        self.p_ground = shaders.program(ctx, "ground.vert", "ground.frag", defines={"FOG": 1})
        self.p_ground_near = shaders.program(ctx, "ground.vert", "ground.frag")
        self.ground_extent = ground_extent
        self.near_ground = NEAR_GROUND
        self.p_receiver = shaders.program(ctx, "ground_shadow.vert", "ground_shadow.frag", defines=defines)
        self.p_lines = shaders.program(ctx, "lines.vert", "lines.frag")
        self.vao_fighter = self._skinned_vao(self.p_fighter, self.mesh, normals=True)
        self.vao_shadow = self._skinned_vao(self.p_shadow, self.shadow_mesh, normals=False)
        self._ground_buf = ctx.buffer(reserve=16 * 3 * 4, dynamic=True)
        _, near_idx, far_idx = ground_split(np.zeros(3), ground_extent, NEAR_GROUND)
        self.vao_ground = ctx.vertex_array(
            self.p_ground,
            [(self._ground_buf, "3f", "in_position")],
            index_buffer=ctx.buffer(far_idx.tobytes()),
            index_element_size=4,
        )
        self.vao_ground_near = ctx.vertex_array(
            self.p_ground_near,
            [(self._ground_buf, "3f", "in_position")],
            index_buffer=ctx.buffer(near_idx.tobytes()),
            index_element_size=4,
        )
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
        content += [
            (ctx.buffer(mesh.joints.astype("u1").tobytes()), "4u1", "in_joints"),
            (ctx.buffer(mesh.weights.astype("f4").tobytes()), "4f", "in_weights"),
        ]
        return ctx.vertex_array(
            prog, content, index_buffer=ctx.buffer(mesh.indices.astype("u4").tobytes()), index_element_size=4
        )

    def resize(self, size: tuple[int, int], samples: int | None = None) -> None:
        """(Re)create the framebuffers for ``size``; ``samples`` is clamped to what the context supports (0 or 1 =
        off)."""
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
        return dict(
            u_light_dir=L.direction(),
            u_light_color=light,
            u_sky_color=srgb_to_linear(L.ambient_sky),
            u_ground_color=srgb_to_linear(L.ambient_ground),
            u_shadow_texel=1.0 / self.shadow_size,
            u_shadow_strength=L.shadow_strength,
            u_light_view_proj=light_vp,
            u_eye=eye,
            u_shadow_map=0,
            u_ambient=srgb_to_linear(L.ambient_sky),
            u_direct=light * up_ndl,
        )

    def draw(self, fighters: Sequence[FighterPose], camera: Camera, debug: DebugLines | None = None) -> None:
        """Render one frame into ``self.output`` (resolved)."""
        ctx, L = self.ctx, self.lighting
        bones = [
            _mat(skin_matrices(np.asarray(f.rotations, float), np.asarray(f.positions, float), self.inverse_bind))
            for f in fighters
        ]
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
        ctx.cull_face = "back"

        light = np.array(srgb_to_linear(L.light_color)) * L.light_intensity
        lit_up = np.array(srgb_to_linear(L.ambient_sky)) + light * max(float(L.direction()[1]), 0.0)
        ground = dict(
            u_view_proj=view_proj,
            u_eye=eye,
            u_inv_fog2=1.0 / L.fog_distance**2,
            u_fog_color=L.sky_color,
            u_base=to_display(np.array(srgb_to_linear(L.ground_albedo)) * lit_up),
            u_line=to_display(np.array(srgb_to_linear(L.grid_color)) * lit_up),
        )
        _set(self.p_ground, **ground)
        _set(self.p_ground_near, **ground)
        self._ground_buf.write(ground_split(eye, self.ground_extent, self.near_ground)[0].tobytes())
        self.vao_ground_near.render(moderngl.TRIANGLES)
        self.vao_ground.render(moderngl.TRIANGLES)

        self.shadow_map.use(location=0)
        _set(self.p_fighter, u_view_proj=view_proj, **lit)
        for f, b in zip(fighters, bones, strict=True):
            self.p_fighter["u_bones"].write(b)
            _set(self.p_fighter, u_color=srgb_to_linear(f.color))
            self.vao_fighter.render(moderngl.TRIANGLES)

        # ground shadows: multiply the lit ground over the patch where shadows fall; depth-tested (offset) so fighters
        # stay untouched
        if shadows:
            self._patch_buf.write(fit.ground_patch.astype("f4").tobytes())
            _set(self.p_receiver, u_view_proj=view_proj, **lit)
            ctx.disable(moderngl.CULL_FACE)
            ctx.depth_func = "<="
            ctx.polygon_offset = -1.0, -4.0
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.DST_COLOR, moderngl.ZERO
            self.vao_receiver.render(moderngl.TRIANGLE_FAN)
            ctx.disable(moderngl.BLEND)
            ctx.polygon_offset = 0.0, 0.0
            ctx.depth_func = "<"
            ctx.enable(moderngl.CULL_FACE)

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
