"""``fightdemo record``: a script through sim.step, rendered offscreen (EGL) to PNG frames and MP4; and the overlays."""

import numpy as np
import pytest

from tests.test_app_window import _read_png
from tests.test_render_gl import blue_mask, red_mask


@pytest.fixture(scope="module")
def models():
    from fightdemo.game.models import load_models

    return load_models(threads=1)


@pytest.fixture(scope="module")
def egl():
    from fightdemo.render.offscreen import create_context

    try:
        create_context().release()
    except Exception as e:
        pytest.skip(f"no EGL OpenGL 3.3 context: {e}")


def test_record_png_frames_interpolated(tmp_path, models, egl):
    from fightdemo.app.record import record

    out = tmp_path / "frames"
    s = record("assets/scripts/showcase.toml", out, models, frames=3, size=(320, 180), fps=60, progress=False)
    files = sorted(out.glob("frame_*.png"))
    assert s["images"] == 6 and len(files) == 6 and s["finite"]
    imgs = [_read_png(f) for f in files]
    assert all(i.shape == (180, 320, 3) for i in imgs)
    assert red_mask(imgs[-1]).sum() > 100 and blue_mask(imgs[-1]).sum() > 100
    assert any(np.abs(a.astype(int) - b).max() > 0 for a, b in zip(imgs, imgs[1:], strict=False))  # the fight moves


def test_record_mp4(tmp_path, models, egl):
    pytest.importorskip("imageio_ffmpeg")
    from fightdemo.app.overlays import Overlays
    from fightdemo.app.record import record

    out = tmp_path / "fight.mp4"
    s = record(
        "assets/scripts/showcase.toml",
        out,
        models,
        frames=4,
        size=(320, 180),
        overlays=Overlays.from_names(["all"]),
        progress=False,
    )
    data = out.read_bytes()
    assert s["images"] == 4 and s["bytes"] == len(data) > 1000 and data[4:8] == b"ftyp"


def test_record_rejects_bad_outputs(tmp_path, models):
    from fightdemo.app.record import record

    with pytest.raises(ValueError, match="multiple of 30"):
        record("assets/scripts/showcase.toml", tmp_path / "x", models, frames=1, fps=45)
    with pytest.raises(ValueError, match="video file"):
        record("assets/scripts/showcase.toml", tmp_path / "x.avi", models, frames=1)


def test_overlays_draw_what_is_switched_on(models):
    from fightdemo.app.overlays import Overlays, build_overlays
    from fightdemo.app.session import Session
    from fightdemo.game import colliders as game_colliders
    from fightdemo.input.command import Command
    from fightdemo.render.debug import DebugLines

    with pytest.raises(ValueError, match="unknown debug overlay"):
        Overlays.from_names(["serie"])
    s = Session.start(models, n=2, overlays=Overlays(series=True))
    info = s.advance([Command(move=(0.0, 1.0)), Command.idle()])
    none = build_overlays(Overlays(), s.fighters, info, s.views, models)
    assert not none.segments and not none.points
    series = build_overlays(Overlays(series=True), s.fighters, info, s.views, models)
    # one mixed curve per channel per fighter (12 x 2), plus the module curves of the owned channels
    assert len(series.points) == 24 and len(series.segments) > 24
    gating = build_overlays(Overlays(gating=True), s.fighters, info, s.views, models)
    assert len(gating.segments) == 2 * (info.gating.shape[1] * 4 + 1)
    colliders = build_overlays(Overlays(colliders=True), s.fighters, info, s.views, models)
    assert len(colliders.segments) > 0
    one = DebugLines()
    one.capsule(np.zeros(3), np.ones(3), 0.1)
    assert len(colliders.segments) == 2 * len(game_colliders.NAMES) * len(
        one.segments
    )  # the game's 16 capsules per fighter


def test_ground_patch_holds_every_shadow():
    from fightdemo.render.demo import two_fighters
    from fightdemo.render.offscreen import all_joint_positions
    from fightdemo.render.renderer import Lighting, fit_shadow

    pts = all_joint_positions(two_fighters(0.3))
    d = Lighting().direction()
    patch = fit_shadow(pts, d, 768).ground_patch
    lo, hi = patch.min(0), patch.max(0)
    shadows = pts - d * (pts[:, 1:2] / d[1])
    assert (shadows[:, [0, 2]] >= lo[[0, 2]]).all() and (shadows[:, [0, 2]] <= hi[[0, 2]]).all()
    assert (hi - lo)[[0, 2]].prod() < 12.0  # a few square metres, not the shadow map's whole footprint


def test_hit_positions_from_what_the_game_reports():
    from types import SimpleNamespace

    from fightdemo.app.overlays import draw_hits
    from fightdemo.render.debug import DebugLines

    lines = DebugLines()
    events = [
        {"type": "hit", "position": [0, 1, 0]},
        {"type": "block", "position": [1, 1, 0]},
        {"type": "launch"},
        {"type": "hit"},
    ]
    draw_hits(lines, SimpleNamespace(events=events))
    assert len(lines.segments) == 6  # a 3-line star per hit or block with a position
    draw_hits(lines, SimpleNamespace())  # a step info without events draws nothing
    assert len(lines.segments) == 6
