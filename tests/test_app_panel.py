"""Designer panel state (no window): TOML round trip, edits, save/reload/hot reload, and that a changed mask changes
the next step's mixed control series; plus the fixed-step clock and the HUD numbers."""

import os
import re
import shutil
import tomllib

import numpy as np
import pytest

from fightdemo.app.clock import FixedStep
from fightdemo.app.hud import Timings, hud_lines
from fightdemo.app.layers_toml import channel_table, same_config, to_toml
from fightdemo.app.panel_state import PanelState
from fightdemo.layering import CHANNELS, DEFAULT_PATH, load_config, parse_config


def test_toml_round_trip_keeps_masks_and_comments():
    cfg = load_config()
    template = DEFAULT_PATH.read_text()
    text = to_toml(cfg, template)
    assert same_config(parse_config(tomllib.loads(text)), cfg)
    assert same_config(parse_config(tomllib.loads(to_toml(cfg))), cfg)  # without a template too
    comments = [line for line in template.splitlines() if line.startswith("#")]
    assert comments and all(c in text.splitlines() for c in comments)


def test_channel_table_groups_and_single_channels():
    v = np.full(len(CHANNELS), -np.inf)
    assert channel_table(v, -np.inf) == "{}"
    v[[CHANNELS.index("LowerArm_R"), CHANNELS.index("Hand_R")]] = 2.0
    v[CHANNELS.index("Hand_L")] = 1.5
    assert channel_table(v, -np.inf) == "{ Hand_L = 1.5, arm_r = 2 }"
    assert channel_table(np.ones(len(CHANNELS)), -np.inf) == "{ all = 1 }"


@pytest.fixture
def layers_file(tmp_path):
    path = tmp_path / "layers.toml"
    shutil.copy(DEFAULT_PATH, path)
    return path


def test_panel_edit_save_reload_and_hot_reload(layers_file):
    state = PanelState.from_config(load_config(layers_file))
    assert not state.dirty and state.priority("punch", "arm_r") == 2 and state.priority("punch", "root") is None
    state.set_priority("punch", "arm_r", None)
    state.set_priority("punch", "root", 7)
    state.set_gain("kick", "leg_r", 0.5)
    state.set_blend("punch", blend_in=9, blend_out=-3)
    assert state.dirty
    p = state.behaviour("punch").priorities
    assert np.isneginf(p[CHANNELS.index("Hand_R")]) and p[CHANNELS.index("root")] == 7
    assert state.behaviour("punch").blend_in == 9 and state.behaviour("punch").blend_out == 0
    edited = state.config
    state.save()
    assert not state.dirty and same_config(load_config(layers_file), edited)
    assert not state.poll_file()  # our own save does not count as a change on disk
    state.set_priority("kick", "spine", 1)
    state.revert()
    assert same_config(state.config, edited)
    # another editor changes the file: the next poll takes it
    text, n = re.subn(
        r"\[kick\]\npriority = \{[^}]*\}", "[kick]\npriority = { leg_l = 3, leg_r = 3 }", layers_file.read_text()
    )
    assert n == 1
    layers_file.write_text(text)
    os.utime(layers_file, ns=(state.config.mtime_ns + 10**9, state.config.mtime_ns + 10**9))
    assert state.poll_file() and state.priority("kick", "spine") is None
    # a broken file keeps the masks and says why
    layers_file.write_text("[kick\n")
    os.utime(layers_file, ns=(state.config.mtime_ns + 2 * 10**9,) * 2)
    assert not state.poll_file() and state.message.startswith("not reloaded") and state.priority("kick", "leg_l") == 3


def test_changed_mask_changes_the_next_steps_mixed_series(layers_file):
    from fightdemo.app.overlays import Overlays
    from fightdemo.app.series_view import control_series
    from fightdemo.app.session import Session
    from fightdemo.game.models import load_models
    from fightdemo.input.command import Command

    models = load_models(threads=1, layers=layers_file)
    session = Session.start(models, n=1, overlays=Overlays(series=True))
    walk = [Command(move=(0.0, 1.0))]
    for _ in range(12):  # locomotion ramps in fully (blend_in 8)
        session.advance(walk)
    assert session.views[0].modules["locomotion"][1] == 1.0
    before = control_series(session.fighters, walk, models)[0].mixed
    fighters = session.fighters
    # the designer hands the right arm from locomotion (layer 1) back to idle (layer 0)
    session.panel.set_priority("locomotion", "arm_r", None)
    session.advance(walk)
    assert models.layers is session.panel.config  # the step ran on the edited masks
    after = session.views[0].mixed  # the series the step just fed the generator
    arm = [CHANNELS.index(c) - 1 for c in ("LowerArm_R", "Hand_R")]
    rest = [k for k in range(len(CHANNELS) - 1) if k not in arm]
    assert np.abs(after.keys[:, arm] - before.keys[:, arm]).max() > 1e-3
    np.testing.assert_allclose(after.keys[:, rest], before.keys[:, rest], atol=1e-9)
    np.testing.assert_allclose(after.root, before.root, atol=1e-9)
    # and the step's pose differs from the one the unedited masks give
    from fightdemo.game.sim import step

    models.layers = load_config(layers_file)
    unedited, _ = step(fighters, walk, models)
    assert np.abs(unedited[0].character.positions - session.fighters[0].character.positions).max() > 1e-4


def test_fixed_step_clock():
    c = FixedStep(dt=0.1, max_steps=3)
    assert c.tick(0.05) == (0, pytest.approx(0.5))
    steps, alpha = c.tick(0.1)
    assert steps == 1 and alpha == pytest.approx(0.5)
    assert c.tick(5.0) == (3, 0.0)  # a long stall: at most 3 steps, the backlog dropped
    assert c.tick(0.3, paused=True) == (0, 1.0)


def test_hud_lines():
    t = Timings(alpha=0.5)
    t.add_all({"modules": 2.0, "layering": 1.0, "inference": 3.0, "character": 1.0})
    t.add("input", 0.2)
    t.add("render", 10.0)
    t.add("render", 20.0)
    t.frame(0.02)
    lines = hud_lines(t)
    assert lines[0].startswith(" 50.0 fps")
    assert any("render (scene)" in s and "15.00" in s for s in lines) and any("IK + character" in s for s in lines)
    assert lines[-1].strip().startswith("step total") and "7.00" in lines[-1]


def test_panel_and_hud_draw_without_a_window(layers_file):
    """The imgui code runs headless (no renderer backend needed to build the draw lists); clicks are not simulated."""
    imgui = pytest.importorskip("imgui_bundle").imgui
    from fightdemo.app.overlays import Overlays
    from fightdemo.app.ui import draw_hud, draw_panel

    ctx = imgui.create_context()
    try:
        io = imgui.get_io()
        io.display_size = imgui.ImVec2(1280, 720)
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures.value
        state = PanelState.from_config(load_config(layers_file))
        t = Timings()
        t.add_all({"modules": 1.0, "inference": 2.0})
        t.frame(1 / 60)
        for _ in range(3):
            io.delta_time = 1 / 60
            imgui.new_frame()
            draw_panel(state, Overlays(), [{"idle": 1.0, "punch": 0.5}], expanded=state.behaviours)
            draw_hud(t, np.full((2, 8), 1 / 8), (1280, 720))
            imgui.render()
        assert imgui.get_draw_data().total_vtx_count > 0
        assert not state.dirty
    finally:
        imgui.destroy_context(ctx)


def test_series_view_is_what_the_step_feeds_the_generator(layers_file):
    """control_series (what the next step would mix) must give exactly the generator input sim.step builds (the
    generator is wrapped to capture it), so the overlay and the panel test see the real thing."""
    from fightdemo.app.series_view import control_series
    from fightdemo.character import generator_input
    from fightdemo.game.fighter import start_fighters
    from fightdemo.game.models import load_models
    from fightdemo.game.sim import step
    from fightdemo.input.command import Command

    models = load_models(threads=1, layers=layers_file)
    fighters = start_fighters(models, 2)
    commands = [Command(move=(0.3, 1.0), punch=True), Command(move=(-1.0, 0.0))]
    seen = []
    generator = models.generator

    class Capture:
        def run(self, x):
            seen.append(np.array(x))
            return generator.run(x)

    for _ in range(6):
        views = control_series(fighters, commands, models)
        models.generator = Capture()
        try:
            fighters_before = fighters
            fighters, _ = step(fighters, commands, models)
        finally:
            models.generator = generator
        want = np.stack([generator_input(f.character, v.mixed) for f, v in zip(fighters_before, views, strict=True)])
        np.testing.assert_allclose(seen[-1], want, atol=1e-6)
        commands = [Command(move=(0.3, 1.0)), Command(move=(-1.0, 0.0))]
