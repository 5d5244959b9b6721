"""Debug overlays built into :class:`DebugLines`, each switched by a flag in :class:`Overlays` (the UI's toggles).

- series: every active module's future control series as 3D curves in its layer colour (only the channels its mask
  owns), and the mixed result in white with its sample points;
- contacts: feet held by the contact locks (a ring at the lock target), free feet with a small dot;
- colliders: the 16 capsules the game tests contacts with (:func:`fightdemo.game.colliders.capsules`); hits: a star
  at the striking joint of every hit and block the step reports (its ``events``);
- redirected: the opponent-relative frame attacks are redirected in (axes at the opponent's root, facing back,
  and the line between the fighters);
- gating: the generator's expert weights as bars above each fighter's head, facing the camera.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fightdemo import quat
from fightdemo.app.series_view import SeriesView, channel_curves
from fightdemo.game import colliders
from fightdemo.game.fighter import Fighter
from fightdemo.game.models import Models
from fightdemo.layering import CHANNELS
from fightdemo.render.debug import DebugLines
from fightdemo.skeleton import CANONICAL

LAYER_COLORS = {
    "idle": (0.55, 0.55, 0.60), "locomotion": (0.20, 0.85, 0.35), "punch": (1.00, 0.55, 0.10),
     "kick": (0.95, 0.20, 0.75),
    "signature": (1.00, 0.90, 0.10), "advanced_l": (0.10, 0.85, 0.95), "advanced_r": (0.35, 0.55, 1.00),
     "avoid": (0.60, 0.35, 1.00),
    "targeting": (1.00, 0.30, 0.30), "reaction": (0.80, 0.80, 0.20),
}  # fmt: skip
MIXED_COLOR = (1.0, 1.0, 1.0)


@dataclass
class Overlays:
    """Which debug overlays are drawn (the panel's checkboxes, ``fightdemo record --debug``)."""

    series: bool = False
    contacts: bool = False
    colliders: bool = False
    hits: bool = False
    redirected: bool = False
    gating: bool = False

    @classmethod
    def from_names(cls, names: Sequence[str]) -> Overlays:
        """Overlays with the named flags on; 'all' turns every one on. Unknown names raise ValueError."""
        known = [f for f in cls.__dataclass_fields__]
        bad = [n for n in names if n not in known and n != "all"]
        if bad:
            raise ValueError(f"unknown debug overlay(s) {bad} (choose from {known} or all)")
        return cls(**{f: ("all" in names or f in names) for f in known})

    def any(self) -> bool:
        return any(getattr(self, f) for f in self.__dataclass_fields__)


def layer_color(name: str) -> tuple[float, float, float]:
    """A behaviour's layer colour (a stable hash colour for behaviours the table does not know)."""
    if name in LAYER_COLORS:
        return LAYER_COLORS[name]
    h = (sum(map(ord, name)) * 0.61803) % 1.0
    return tuple(float(0.5 + 0.45 * np.cos(2 * np.pi * (h + k / 3))) for k in range(3))


def owned_channels(models: Models, name: str) -> tuple[str, ...]:
    """Channels whose series a behaviour contributes: the ones its mask owns, or (additive mode) the ones with a
    gain."""
    b = models.layers.behaviours.get(name)
    if b is None:
        return CHANNELS
    mask = np.asarray(b.gains) != 0 if b.mode == "additive" else np.isfinite(b.priorities)
    return tuple(c for c, m in zip(CHANNELS, mask, strict=True) if m)


def draw_series(lines: DebugLines, views: Sequence[SeriesView], models: Models) -> None:
    for view in views:
        for name, (series, weight) in view.modules.items():
            color = (*layer_color(name), 0.35 + 0.6 * weight)
            for curve in channel_curves(view, series, owned_channels(models, name)).values():
                lines.polyline(curve, color)
        for curve in channel_curves(view, view.mixed).values():
            lines.polyline(curve, MIXED_COLOR)
            lines.point(curve, MIXED_COLOR)


def draw_contacts(lines: DebugLines, fighters: Sequence[Fighter]) -> None:
    for f in fighters:
        feet = f.character.feet
        for side, joint in enumerate(("Foot_L", "Foot_R")):
            if feet.locked[side]:
                lines.circle(
                    feet.target[side] * np.array([1.0, 0.0, 1.0]) + np.array([0.0, 0.01, 0.0]),
                    np.array([0.0, 1.0, 0.0]),
                    0.09,
                    (1.0, 0.9, 0.1),
                )
            else:
                lines.point(f.character.positions[CANONICAL.index(joint)], (0.3, 0.8, 1.0))


def draw_colliders(lines: DebugLines, fighters: Sequence[Fighter]) -> None:
    for f in fighters:
        for (pa, pb), r in zip(
            colliders.capsules(f.character.rotations, f.character.positions), colliders.RADII, strict=True
        ):
            lines.capsule(pa, pb, float(r), (0.2, 1.0, 0.3, 0.7))


def draw_hits(lines: DebugLines, info: object) -> None:
    """A star at the striking joint of each hit and block of the step (events of ``fightdemo.game.sim.StepInfo``)."""
    for e in getattr(info, "events", None) or ():
        if e.get("type") in ("hit", "block") and "position" in e:
            c = np.asarray(e["position"], float)
            for d in np.eye(3):
                lines.line(c - 0.12 * d, c + 0.12 * d, (1.0, 0.15, 0.1))


def draw_redirected(lines: DebugLines, fighters: Sequence[Fighter]) -> None:
    if len(fighters) < 2:
        return
    for k, f in enumerate(fighters):
        other = fighters[(k + 1) % len(fighters)]
        o, me = np.array(other.character.root_pos, float), np.array(f.character.root_pos, float)
        fwd = me - o
        fwd[1] = 0.0
        n = np.linalg.norm(fwd)
        if n < 1e-6:
            continue
        fwd /= n
        right = np.cross(np.array([0.0, 1.0, 0.0]), fwd)
        base = o + np.array([0.0, 0.02, 0.0])
        lines.line(base, base + 0.5 * fwd, (0.2, 0.4, 1.0))
        lines.line(base, base + 0.5 * right, (1.0, 0.2, 0.2))
        lines.line(base, base + np.array([0.0, 0.5, 0.0]), (0.2, 1.0, 0.2))
        lines.line(base, me + np.array([0.0, 0.02, 0.0]), (1.0, 0.4, 0.4, 0.5))


def draw_gating(
    lines: DebugLines, fighters: Sequence[Fighter], gating: np.ndarray | None, camera_right: np.ndarray
) -> None:
    if gating is None:
        return
    right = np.asarray(camera_right, float)
    up = np.array([0.0, 1.0, 0.0])
    for f, g in zip(fighters, np.asarray(gating), strict=False):
        head = f.character.positions[CANONICAL.index("Head")] + np.array([0.0, 0.35, 0.0])
        k = len(g)
        width = 0.06
        for i, w in enumerate(g):
            x = head + right * (i - (k - 1) / 2) * width
            color = layer_color(f"expert{i}")
            for dx in np.linspace(-0.02, 0.02, 4):  # a bar: a few parallel lines
                lines.line(x + right * dx, x + right * dx + up * (0.02 + 0.4 * float(w)), color)
        lines.line(head - right * (k / 2) * width, head + right * (k / 2) * width, (0.1, 0.1, 0.1))


def build_overlays(
    flags: Overlays,
    fighters: Sequence[Fighter],
    info: object | None,
    views: Sequence[SeriesView] | None,
    models: Models,
    camera_yaw: float = 0.0,
    lines: DebugLines | None = None,
) -> DebugLines:
    """DebugLines with the switched-on overlays for this step (``views`` from :func:`step_views`, needed for
    ``series``)."""
    lines = lines or DebugLines(on_top=True, point_size=4.0)
    if flags.series and views:
        draw_series(lines, views, models)
    if flags.contacts:
        draw_contacts(lines, fighters)
    if flags.colliders:
        draw_colliders(lines, fighters)
    if flags.hits and info is not None:
        draw_hits(lines, info)
    if flags.redirected:
        draw_redirected(lines, fighters)
    if flags.gating and info is not None:
        right = quat.rotate(quat.from_yaw(np.asarray(camera_yaw, float)), np.array([1.0, 0.0, 0.0]))
        draw_gating(lines, fighters, getattr(info, "gating", None), right)
    return lines
