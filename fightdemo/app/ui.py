"""The designer panel and the HUD in Dear ImGui (imgui-bundle), drawn on the game window's OpenGL context.

The panel edits a :class:`PanelState` (per behaviour: mode, layer priority per channel group with an 'owned'
checkbox, additive offset gains, blend in/out frames; save / reload / revert; the debug overlay toggles); the
game loop hands ``state.config`` to the next simulation step. The HUD shows fps, per-stage milliseconds and the
generator's expert gating weights as bars.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np
from imgui_bundle import imgui

from fightdemo.app.hud import Timings, hud_lines
from fightdemo.app.overlays import Overlays, layer_color
from fightdemo.app.panel_state import PANEL_GROUPS, PanelState
from fightdemo.layering import MODES, MODULES

PRIORITY_RANGE = (0.0, 10.0)
GAIN_RANGE = (-2.0, 2.0)
BLEND_RANGE = (0.0, 60.0)


def draw_panel(
    state: PanelState,
    overlays: Overlays,
    behaviour_weights: Sequence[dict[str, float]] = (),
    expanded: Collection[str] = (),
) -> None:
    """The designer window: one collapsible section per behaviour (those in ``expanded`` open at first), file buttons,
    overlay toggles."""
    imgui.set_next_window_pos(imgui.ImVec2(10, 10), imgui.Cond_.first_use_ever.value)
    imgui.set_next_window_size(imgui.ImVec2(430, 620), imgui.Cond_.first_use_ever.value)
    imgui.begin("Layer masks (designer)")
    imgui.text_wrapped(f"{state.config.path}{'  (edited, not saved)' if state.dirty else ''}")
    if imgui.button("Save"):
        state.save()
    imgui.same_line()
    if imgui.button("Reload"):
        state.reload()
    imgui.same_line()
    if imgui.button("Revert"):
        state.revert()
    if state.message:
        imgui.text_wrapped(state.message)
    imgui.separator()
    imgui.text("Debug drawing")
    for i, name in enumerate(Overlays.__dataclass_fields__):
        if i % 3:
            imgui.same_line()
        _, value = imgui.checkbox(name, getattr(overlays, name))
        setattr(overlays, name, value)
    imgui.separator()
    active = {name: w for weights in behaviour_weights for name, w in weights.items()}
    for name in state.behaviours:
        if name in expanded:
            imgui.set_next_item_open(True, imgui.Cond_.once.value)
        _behaviour_section(state, name, active.get(name))
    imgui.end()


def _behaviour_section(state: PanelState, name: str, weight: float | None) -> None:
    r, g, b = layer_color(name)
    imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(r, g, b, 1.0))
    label = f"{name}{'' if weight is None else f'  (weight {weight:.2f})'}###{name}"
    open_ = imgui.collapsing_header(label)
    imgui.pop_style_color()
    if not open_:
        return
    imgui.push_id(name)
    beh = state.behaviour(name)
    mode_index = MODES.index(beh.mode)
    changed, mode_index = imgui.combo("mode", mode_index, list(MODES))
    if changed:
        state.set_mode(name, MODES[mode_index])
    if name in MODULES:  # learned network or stand-in (analytic redirect, motion matching)
        choices = list(MODULES[name])
        changed, k = imgui.combo("module", choices.index(beh.module or choices[0]), choices)
        if changed:
            state.set_module(name, choices[k])
    changed, v = imgui.drag_float("blend in (frames)", beh.blend_in, 0.2, *BLEND_RANGE, "%.0f")
    if changed:
        state.set_blend(name, blend_in=round(v))
    changed, v = imgui.drag_float("blend out (frames)", beh.blend_out, 0.2, *BLEND_RANGE, "%.0f")
    if changed:
        state.set_blend(name, blend_out=round(v))
    if imgui.begin_table("groups", 4, imgui.TableFlags_.borders_inner_h.value):
        for head in ("group", "owned", "priority", "gain"):
            imgui.table_setup_column(head)
        imgui.table_headers_row()
        for group in PANEL_GROUPS:
            imgui.push_id(group)
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(group)
            imgui.table_next_column()
            p = state.priority(name, group)
            changed, owned = imgui.checkbox("##owned", p is not None)
            if changed:
                state.set_priority(name, group, (0.0 if p is None else p) if owned else None)
            imgui.table_next_column()
            if p is not None:
                imgui.set_next_item_width(-1)
                changed, v = imgui.drag_float("##priority", p, 0.05, *PRIORITY_RANGE, "%.0f")
                if changed:
                    state.set_priority(name, group, round(v))
            imgui.table_next_column()
            imgui.set_next_item_width(-1)
            changed, v = imgui.drag_float("##gain", state.gain(name, group), 0.01, *GAIN_RANGE, "%.2f")
            if changed:
                state.set_gain(name, group, v)
            imgui.pop_id()
        imgui.end_table()
    imgui.pop_id()


def draw_hud(
    timings: Timings, gating: np.ndarray | None, display_size: tuple[float, float], paused: bool = False
) -> None:
    """Timings and gating bars in a small transparent window in the top right corner."""
    imgui.set_next_window_pos(imgui.ImVec2(display_size[0] - 10, 10), imgui.Cond_.always.value, imgui.ImVec2(1.0, 0.0))
    imgui.set_next_window_bg_alpha(0.55)
    flags = (
        imgui.WindowFlags_.no_decoration
        | imgui.WindowFlags_.always_auto_resize
        | imgui.WindowFlags_.no_saved_settings
        | imgui.WindowFlags_.no_focus_on_appearing
        | imgui.WindowFlags_.no_nav
        | imgui.WindowFlags_.no_move
    ).value
    imgui.begin("HUD", None, flags)
    if paused:
        imgui.text("PAUSED (F3)")
    for line in hud_lines(timings):
        imgui.text(line)
    if gating is not None:
        imgui.separator()
        imgui.text("expert gating weights")
        for k, g in enumerate(np.asarray(gating, dtype=np.float32)):
            top = int(np.argmax(g))
            imgui.plot_histogram(
                f"fighter {k + 1}",
                np.ascontiguousarray(g),
                0,
                f"max {top}: {g[top]:.2f}",
                0.0,
                1.0,
                imgui.ImVec2(200, 44),
            )
    imgui.end()
