"""Offscreen rendering through EGL (Mesa llvmpipe on CI: Debian libegl1 libgl1 libgl1-mesa-dri)."""

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.render import shaders
from fightdemo.render.camera import Camera, frame_fighters
from fightdemo.render.debug import DebugLines
from fightdemo.render.demo import bent_elbow_local, two_fighters
from fightdemo.render.offscreen import all_joint_positions, create_context, render_frames
from fightdemo.render.pose import BLUE, RED, pose_from_local
from fightdemo.render.renderer import Renderer
from fightdemo.render.skinning import skin_mesh
from fightdemo.skeleton import CANONICAL, hip_height

SIZE = (320, 240)
ASPECT = SIZE[0] / SIZE[1]


@pytest.fixture(scope="module")
def ctx():
    try:
        c = create_context()
    except Exception as e:  # no EGL / no Mesa drivers installed
        pytest.skip(f"no EGL OpenGL 3.3 context ({type(e).__name__}: {e}); install libegl1 libgl1 libgl1-mesa-dri")
    yield c
    c.release()


@pytest.fixture(scope="module")
def renderer(ctx):
    return Renderer(ctx, SIZE)


def red_mask(img):
    i = img.astype(int)
    return (i[..., 0] > i[..., 1] + 50) & (i[..., 0] > i[..., 2] + 50)


def blue_mask(img):
    i = img.astype(int)
    return (i[..., 2] > i[..., 0] + 50) & (i[..., 2] > i[..., 1] + 30)


def project(cam: Camera, pts: np.ndarray, size=SIZE) -> np.ndarray:
    """Pixel (col, row) of world points, row 0 at the top as in read_pixels()."""
    h = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ cam.view_projection(size[0] / size[1]).T
    ndc = h[:, :2] / h[:, 3:]
    return np.stack([(ndc[:, 0] + 1) / 2 * size[0], (1 - ndc[:, 1]) / 2 * size[1]], 1)


def framed(fighters):
    return frame_fighters(Camera(), all_joint_positions(fighters), ASPECT)


def test_two_fighters_ground_and_sky(renderer):
    fighters = two_fighters(0.3)
    cam = framed(fighters)
    renderer.draw(fighters, cam)
    img = renderer.read_pixels()
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    red, blue = red_mask(img), blue_mask(img)
    assert red.sum() > 1500 and blue.sum() > 1500, (red.sum(), blue.sum())
    # red on the left half, blue on the right
    assert np.nonzero(red)[1].mean() < SIZE[0] / 2 < np.nonzero(blue)[1].mean()
    sky = np.array(renderer.lighting.sky_color) * 255
    assert np.abs(img[2].astype(float) - sky).max() < 3  # top row is sky
    bottom = img[-10:].reshape(-1, 3).astype(float)
    assert np.abs(bottom - sky).max(axis=1).min() > 8  # bottom rows are ground, not sky


def test_ground_shadow_falls_away_from_the_light(renderer):
    fighters = two_fighters(0.3)
    cam = framed(fighters)
    renderer.draw(fighters, cam)
    lit_img = renderer.read_pixels().astype(float)
    renderer.lighting.shadow_strength = 0.0
    try:
        renderer.draw(fighters, cam)
        open_img = renderer.read_pixels().astype(float)
    finally:
        renderer.lighting.shadow_strength = 1.0
    d = renderer.lighting.direction()
    chest = CANONICAL.index("Chest")
    fighter = red_mask(lit_img) | blue_mask(lit_img)
    for f in fighters:
        c = f.positions[chest]
        shadow = c - d * (c[1] / d[1])  # where the chest's shadow lands on y = 0
        x, y = np.round(project(cam, shadow[None])[0]).astype(int)
        win = (slice(y - 2, y + 3), slice(x - 2, x + 3))
        assert not fighter[win].any()
        assert lit_img[win].mean() < 0.8 * open_img[win].mean(), (lit_img[win].mean(), open_img[win].mean())
    # far from the fighters the ground is the same with and without shadows
    np.testing.assert_allclose(lit_img[-5:, :20], open_img[-5:, :20], atol=1)


def test_shader_skinning_matches_numpy(ctx, renderer):
    q = bent_elbow_local(75.0)
    q[0] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.6)
    q[CANONICAL.index("UpperLeg_R")] = quat.from_axis_angle(np.array([1.0, 0.2, 0]), -0.9)
    pose = pose_from_local(q, np.array([0.3, 0.9, -0.2]))
    mesh = renderer.mesh
    prog = shaders.program(ctx, "skinned.vert", varyings=("v_world", "v_normal"))
    from fightdemo.render.renderer import _mat
    from fightdemo.render.skinning import skin_matrices

    prog["u_bones"].write(_mat(skin_matrices(pose.rotations, pose.positions, renderer.inverse_bind)))
    bufs = [
        (ctx.buffer(mesh.positions.tobytes()), "3f", "in_position"),
        (ctx.buffer(mesh.normals.tobytes()), "3f", "in_normal"),
        (ctx.buffer(mesh.joints.tobytes()), "4u1", "in_joints"),
        (ctx.buffer(mesh.weights.tobytes()), "4f", "in_weights"),
    ]
    vao = ctx.vertex_array(prog, bufs)
    out = ctx.buffer(reserve=mesh.n_vertices * 6 * 4)
    vao.transform(out, vertices=mesh.n_vertices)
    got = np.frombuffer(out.read(), np.float32).reshape(-1, 6)
    pos, nrm = skin_mesh(mesh, pose.rotations, pose.positions, renderer.inverse_bind)
    np.testing.assert_allclose(got[:, :3], pos, atol=2e-5)
    gn = got[:, 3:] / np.linalg.norm(got[:, 3:], axis=1, keepdims=True)
    np.testing.assert_allclose(gn, nrm, atol=1e-4)


def test_silhouette_matches_cpu_projection(renderer):
    q = bent_elbow_local(90.0)
    pose = pose_from_local(q, np.array([0.0, hip_height(), 0.0]), RED)
    cam = Camera(target=(0.1, 1.0, 0.0), yaw=0.4, pitch=0.25, distance=3.2)
    renderer.draw([pose], cam)
    mask = red_mask(renderer.read_pixels())
    pos, _ = skin_mesh(renderer.mesh, pose.rotations, pose.positions, renderer.inverse_bind)
    px = project(cam, pos)
    ys, xs = np.nonzero(mask)
    # bounding boxes agree within 2 pixels
    assert abs(xs.min() - px[:, 0].min()) < 2.5 and abs(xs.max() - px[:, 0].max()) < 2.5
    assert abs(ys.min() - px[:, 1].min()) < 2.5 and abs(ys.max() - px[:, 1].max()) < 2.5
    # (nearly) every projected vertex lands on a fighter pixel (1-pixel tolerance at the silhouette)
    grown = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            grown |= np.roll(np.roll(mask, dy, 0), dx, 1)
    c = np.clip(np.floor(px).astype(int), 0, [SIZE[0] - 1, SIZE[1] - 1])
    assert grown[c[:, 1], c[:, 0]].mean() > 0.99


def test_bent_elbow_has_no_hole(renderer):
    pose = pose_from_local(bent_elbow_local(90.0), np.array([0.0, hip_height(), 0.0]), BLUE)
    s = CANONICAL
    chain = [pose.positions[s.index(n)] for n in ("UpperArm_L", "LowerArm_L", "Hand_L")]
    elbow = chain[1]
    cam = Camera(target=tuple(elbow + np.array([0.0, 0.0, 0.1])), yaw=0.0, pitch=1.2, distance=1.3)  # from above
    renderer.draw([pose], cam)
    mask = blue_mask(renderer.read_pixels())
    pts = np.concatenate([np.linspace(chain[0], chain[1], 40), np.linspace(chain[1], chain[2], 40)])
    px = np.round(project(cam, pts)).astype(int)
    assert mask[px[:, 1], px[:, 0]].all()
    # and the whole neighbourhood of the bent joint is covered
    x, y = np.round(project(cam, elbow[None])[0]).astype(int)
    assert mask[y - 3 : y + 4, x - 3 : x + 4].all()


def test_far_apart_fighters_both_visible(ctx):
    frames = list(render_frames([two_fighters(0.0, separation=s) for s in (1.5, 8.0, 8.0)], size=SIZE, ctx=ctx))
    for img in frames:
        assert red_mask(img).sum() > 100 and blue_mask(img).sum() > 100
    for img in frames[1:]:  # both whole: nothing of either fighter touches the image border
        for m in (red_mask(img), blue_mask(img)):
            assert not (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())


def test_debug_lines_and_msaa(ctx):
    r = Renderer(ctx, SIZE, samples=4)
    assert r.samples in (0, 4)
    fighters = two_fighters(0.0)
    dbg = DebugLines(on_top=True, point_size=8.0)
    dbg.polyline(np.array([[-1.5, 0.05, 0.5], [0.0, 0.05, 0.8], [1.5, 0.05, 0.5]]), (1.0, 1.0, 0.0))
    dbg.capsule(np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.5, 0.0]), 0.15, (0.0, 1.0, 0.0))
    dbg.point(np.array([[0.0, 0.6, 0.0]]), (1.0, 0.0, 1.0))
    cam = framed(fighters)
    r.draw(fighters, cam, dbg)
    img = r.read_pixels().astype(int)
    yellow = (img[..., 0] > 200) & (img[..., 1] > 200) & (img[..., 2] < 80)
    green = (img[..., 1] > 200) & (img[..., 0] < 80) & (img[..., 2] < 80)
    magenta = (img[..., 0] > 200) & (img[..., 2] > 200) & (img[..., 1] < 80)
    assert yellow.sum() > 50 and green.sum() > 50 and magenta.sum() > 10
    r.resize((160, 120))
    r.draw(fighters, cam)
    assert r.read_pixels().shape == (120, 160, 3)


def test_elbow_bend_against_bind_pose(renderer):
    """Seen from above, the arm bent 100 degrees covers its bones like the bind-pose arm does, and its area stays within
    what the bind pose covers (a tear would open background along the bones, a crease would lose area)."""
    s = CANONICAL
    names = ("UpperArm_L", "LowerArm_L", "Hand_L")
    root = np.array([0.0, hip_height(), 0.0])
    bind = pose_from_local(bent_elbow_local(0.0), root, BLUE)
    bent = pose_from_local(bent_elbow_local(100.0), root, BLUE)
    elbow = bind.positions[s.index("LowerArm_L")]
    cam = Camera(target=tuple(elbow + np.array([0.0, 0.0, 0.15])), yaw=0.0, pitch=1.5, distance=1.6)
    areas = []
    for pose in (bind, bent):
        renderer.draw([pose], cam)
        mask = blue_mask(renderer.read_pixels())
        chain = [pose.positions[s.index(n)] for n in names]
        pts = np.concatenate([np.linspace(chain[0], chain[1], 40), np.linspace(chain[1], chain[2], 40)])
        px = np.round(project(cam, pts)).astype(int)
        assert mask[px[:, 1], px[:, 0]].all()
        x, y = np.round(project(cam, chain[1][None])[0]).astype(int)
        assert mask[y - 2 : y + 3, x - 2 : x + 3].all()
        x0 = (
            int(project(cam, pose.positions[s.index("Shoulder_L")][None])[0, 0]) + 4
        )  # the arm only: right of the shoulder
        areas.append(int(mask[:, x0:].sum()) if x0 < SIZE[0] else 0)
    assert areas[0] > 500 and 0.85 * areas[0] < areas[1] < 1.05 * areas[0], areas


def test_per_pixel_and_per_vertex_lighting_agree(ctx):
    """The GPU path (per-pixel lighting, full mesh, 4 PCF taps) and the software path draw the same scene alike."""
    fighters = two_fighters(0.3)
    cam = framed(fighters)
    images = []
    for vertex_lighting, taps in ((True, 1), (False, 4)):
        r = Renderer(ctx, SIZE, vertex_lighting=vertex_lighting, shadow_taps=taps)
        r.draw(fighters, cam)
        images.append(r.read_pixels().astype(int))
    a, b = images
    assert red_mask(b).sum() > 1500 and blue_mask(b).sum() > 1500
    assert np.abs(a - b).mean() < 2.0 and (np.abs(a - b).max(axis=2) > 40).mean() < 0.01
