"""The designer panel's state, without a window: the edited layer config, edits per behaviour and channel group,
apply (the next simulation step uses it), save to / reload from the TOML file, hot reload when the file changes.

The imgui panel (``fightdemo.app.ui``) only reads and calls this; tests drive it directly.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fightdemo import resources
from fightdemo.app.layers_toml import same_config, to_toml
from fightdemo.layering import (
    CHANNELS,
    GROUPS,
    MODES,
    MODULES,
    BehaviourConfig,
    LayerConfig,
    LayerConfigError,
    load_config,
    reload_if_changed,
)

PANEL_GROUPS = tuple(g for g in GROUPS if g != "all")  # root, spine, arm_l, arm_r, leg_l, leg_r


def _idx(group: str) -> list[int]:
    if group in GROUPS:
        return [CHANNELS.index(c) for c in GROUPS[group]]
    return [CHANNELS.index(group)]


@dataclass
class PanelState:
    """``config`` is what the game runs on (edits apply at once: the loop hands it to the next step);
    ``saved`` is the file's content as last loaded or saved, so ``dirty`` says whether there is something to save."""

    config: LayerConfig
    saved: LayerConfig
    message: str = ""

    @classmethod
    def from_config(cls, config: LayerConfig) -> PanelState:
        return cls(config, config)

    @property
    def dirty(self) -> bool:
        return not same_config(self.config, self.saved)

    @property
    def behaviours(self) -> tuple[str, ...]:
        return tuple(self.config.behaviours)

    def _edit(self, name: str, **changes: object) -> None:
        b = self.config.behaviour(name)
        self.config = replace(self.config, behaviours={**self.config.behaviours, name: replace(b, **changes)})

    # ---- reads (the panel's widgets)
    def priority(self, name: str, group: str) -> float | None:
        """The group's layer priority, None where the behaviour does not own it; the highest where its channels
        differ."""
        p = self.config.behaviour(name).priorities[_idx(group)]
        return float(p.max()) if np.isfinite(p).any() else None

    def gain(self, name: str, group: str) -> float:
        return float(np.max(self.config.behaviour(name).gains[_idx(group)]))

    # ---- edits
    def set_priority(self, name: str, group: str, value: float | None) -> None:
        """Own the group's channels at layer ``value``, or give them up (None)."""
        p = self.config.behaviour(name).priorities.copy()
        p[_idx(group)] = -np.inf if value is None else float(value)
        self._edit(name, priorities=p)

    def set_gain(self, name: str, group: str, value: float) -> None:
        g = self.config.behaviour(name).gains.copy()
        g[_idx(group)] = float(value)
        self._edit(name, gains=g)

    def set_blend(self, name: str, blend_in: float | None = None, blend_out: float | None = None) -> None:
        """Ramp lengths in 30 Hz frames (>= 0)."""
        b = self.config.behaviour(name)
        self._edit(
            name,
            blend_in=max(0.0, float(b.blend_in if blend_in is None else blend_in)),
            blend_out=max(0.0, float(b.blend_out if blend_out is None else blend_out)),
        )

    def set_mode(self, name: str, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self._edit(name, mode=mode)

    def set_module(self, name: str, module: str) -> None:
        """Choose the control module of a behaviour that has several (layering.MODULES)."""
        if module not in MODULES.get(name, ()):
            raise ValueError(f"{name}: module must be one of {MODULES.get(name, ())}, got {module!r}")
        self._edit(name, module=module)

    def revert(self) -> None:
        """Drop unsaved edits."""
        self.config = replace(self.saved, path=self.config.path, mtime_ns=self.config.mtime_ns)
        self.message = "reverted to the saved masks"

    # ---- file
    def toml(self) -> str:
        """The TOML the file gets on save (its comments kept)."""
        path = Path(self.config.path)
        template = path.read_text() if path.is_file() else ""
        return to_toml(self.config, template)

    def save(self, path: str | Path | None = None) -> Path:
        """Write the edited config to its file (or ``path``; an installed game's shipped file is saved to the user
        folder instead, see :func:`fightdemo.resources.layers_save_path`); the new mtime is recorded so the save does
        not hot-reload itself."""
        path = resources.layers_save_path(path or self.config.path)
        source = path if path.is_file() else Path(self.config.path)
        text = to_toml(self.config, source.read_text() if source.is_file() else "")  # comments and order kept
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        self.config = replace(self.config, path=str(path), mtime_ns=os.stat(path).st_mtime_ns)
        self.saved = self.config
        self.message = f"saved {path}"
        return path

    def reload(self) -> None:
        """Re-read the file, dropping unsaved edits; a broken file keeps the current masks and says why."""
        try:
            self.config = self.saved = load_config(self.config.path)
            self.message = f"reloaded {self.config.path}"
        except LayerConfigError as e:
            self.message = f"not reloaded: {e}"

    def poll_file(self) -> bool:
        """Hot reload: take the file's masks when it changed on disk (edits made here are then replaced). True when
        reloaded."""
        try:
            new = reload_if_changed(self.config)
        except LayerConfigError as e:
            if not self.message.startswith("not reloaded"):
                self.message = f"not reloaded: {e}"
            self.config = replace(
                self.config, mtime_ns=_mtime(self.config.path)
            )  # report a broken file once per change
            return False
        if new is self.config:
            return False
        self.config = self.saved = new
        self.message = f"reloaded {new.path} (changed on disk)"
        return True

    def behaviour(self, name: str) -> BehaviourConfig:
        return self.config.behaviour(name)


def _mtime(path: str) -> int:
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return 0
