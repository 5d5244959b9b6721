"""The control interface (paper section 6): override, additive and blend layering of control series.

Every control module outputs a future :class:`Series` (7 samples, 0 .. +1 s) in the fighter's root
space. :func:`mix` combines them per channel (the root and the 11 key joints): the highest-priority
owner of a channel wins, composited over the lower owners by its blend weight; additive offsets and
additive series are added last. :class:`BlendState` and :func:`step_blend` keep the blend ramps
explicitly; :class:`LayerConfig` holds the animator's layer masks from ``assets/layers.toml``.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fightdemo import kernels, quat, resources, rotmat
from fightdemo.evolve import evolve
from fightdemo.layout import FPS, FUTURE_SAMPLES, FWD, GENERATOR_INPUT, POS, PRESENT, UP, VEL
from fightdemo.skeleton import KEY_JOINTS

DEFAULT_PATH = resources.data_dir("assets") / "layers.toml"  # the shipped masks

CHANNELS: tuple[str, ...] = ("root",) + KEY_JOINTS  # channel 0 is the root, channel 1 + k is key joint k
GROUPS: dict[str, tuple[str, ...]] = {
    "all": CHANNELS,
    "root": ("root",),
    "spine": ("Hips", "Chest", "Head"),
    "arm_l": ("LowerArm_L", "Hand_L"),
    "arm_r": ("LowerArm_R", "Hand_R"),
    "leg_l": ("LowerLeg_L", "Foot_L"),
    "leg_r": ("LowerLeg_R", "Foot_R"),
}
N_CHANNELS = len(CHANNELS)
MODES = ("override", "additive")
# Behaviours whose control module can be chosen (``module = ...`` in their table): the first choice is the default.
MODULES = {"avoid": ("matching", "learned"), "targeting": ("analytic", "learned")}

_ROOT_FIELDS = GENERATOR_INPUT.part("control_root").fields
_RF = {f: i for i, f in enumerate(_ROOT_FIELDS)}
R_POS = np.array([_RF["px"], _RF["pz"]])
R_DIR = np.array([_RF["dx"], _RF["dz"]])
R_VEL = np.array([_RF["vx"], _RF["vz"]])
R_LEN, R_ANG = _RF["length"], _RF["angle"]
assert all(np.array_equal(a, [a[0], a[0] + 1]) for a in (R_POS, R_DIR, R_VEL))
_POS_S, _VEL_S = (
    slice(int(R_POS[0]), int(R_POS[0]) + 2),
    slice(int(R_VEL[0]), int(R_VEL[0]) + 2),
)  # basic slices: no fancy-index copies
_DX, _DZ = int(R_DIR[0]), int(R_DIR[1])
_Z, _Y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
_F64 = np.dtype(np.float64)
_SERIES_ROOT, _SERIES_KEYS = (FUTURE_SAMPLES, len(_ROOT_FIELDS)), (FUTURE_SAMPLES, len(KEY_JOINTS), 12)


# ---------------------------------------------------------------------------------------------- series


@dataclass
class Series:
    """Future control series of one fighter in its current root space: root (7, 8), keys (7, 11, 12)."""

    root: np.ndarray
    keys: np.ndarray

    def __post_init__(self):
        if (
            type(self.root) is not np.ndarray or self.root.dtype is not _F64
        ):  # float64 arrays (the usual case) pass as they are
            self.root = np.asarray(self.root, dtype=float)
        if type(self.keys) is not np.ndarray or self.keys.dtype is not _F64:
            self.keys = np.asarray(self.keys, dtype=float)
        if self.root.shape != _SERIES_ROOT or self.keys.shape != _SERIES_KEYS:
            raise ValueError(
                f"Series needs root {(FUTURE_SAMPLES, len(_ROOT_FIELDS))} and keys "
                f"{(FUTURE_SAMPLES, len(KEY_JOINTS), 12)}, "
                f"got {self.root.shape} and {self.keys.shape}"
            )

    @staticmethod
    def from_control(control_root: np.ndarray, control_keys: np.ndarray) -> Series:
        """The future part (PRESENT .. PRESENT+7) of a full 13-sample series."""
        fut = slice(PRESENT, PRESENT + FUTURE_SAMPLES)
        return Series(np.array(control_root[fut]), np.array(control_keys[fut]))

    def copy(self) -> Series:
        return Series(self.root.copy(), self.keys.copy())


class LazySeries(Series):
    """A :class:`Series` whose arrays are made by ``make()`` (returning root, keys) when first read.

    A module whose series the layering may not read this step hands it over unmade: the idle series turned
    towards the opponent is overridden on every channel while the fighter walks at full weight, and the mix then
    never reads it. Reading ``root`` or ``keys`` makes both, once (the same arrays a :class:`Series` would hold).
    """

    def __init__(self, make: Callable[[], tuple[np.ndarray, np.ndarray]]) -> None:
        self.__dict__["_make"] = make

    def __getattr__(self, name: str):  # only called while root and keys are not made yet
        if name not in ("root", "keys") or "_make" not in self.__dict__:
            raise AttributeError(name)
        Series.__init__(self, *self.__dict__["_make"]())
        del self.__dict__["_make"]
        return self.__dict__[name]


def orthonormalize(fwd: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gram-Schmidt: unit forward, and up made orthogonal to it and unit."""
    f = fwd / np.maximum(np.sqrt((fwd * fwd).sum(axis=-1, keepdims=True)), 1e-12)
    u = up - f * (up * f).sum(axis=-1, keepdims=True)
    return f, u / np.maximum(np.sqrt((u * u).sum(axis=-1, keepdims=True)), 1e-12)


def _axes_quat(fwd: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation taking +Z onto fwd and +Y onto up (Gram-Schmidt first)."""
    return quat.from_matrix(rotmat.axes_matrix(fwd, up))


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a + t * (b - a)


def blend_keys(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Key-joint samples (..., 12) from a to b by t (broadcast to a[..., 0]): positions and velocities lerp, axes
    slerp. Float64 samples (the mix's) blend compiled; others (the idle clips' float32 crossfade) in numpy."""
    if a.dtype == _F64 and b.dtype == _F64:  # the mix's case: one compiled pass (kernels.layering.blend_keys)
        shape = np.broadcast_shapes(a.shape, b.shape)
        flat = (-1, shape[-1])
        out = np.empty(shape)
        kernels.layering.blend_keys(
            np.ascontiguousarray(np.broadcast_to(a, shape)).reshape(flat),
            np.ascontiguousarray(np.broadcast_to(b, shape)).reshape(flat),
            np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=float), shape[:-1])).reshape(-1),
            out.reshape(flat),
        )
        return out
    return blend_keys_numpy(a, b, t)


def blend_keys_numpy(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """:func:`blend_keys` in numpy, in the inputs' precision (the reference of ``kernels.layering.blend_keys``)."""
    t = np.broadcast_to(np.asarray(t, dtype=float), a.shape[:-1])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    tt = t[..., None]
    out[..., POS] = _lerp(a[..., POS], b[..., POS], tt)
    out[..., VEL] = _lerp(a[..., VEL], b[..., VEL], tt)
    ab = np.array(np.broadcast_arrays(a, b))  # both frames in one conversion
    qab = _axes_quat(ab[..., FWD], ab[..., UP])
    q = quat.slerp(qab[0], qab[1], t)
    m = quat.to_matrix(q)
    out[..., FWD], out[..., UP] = m[..., :, 2], m[..., :, 1]
    return np.where(tt >= 1.0, b, np.where(tt <= 0.0, a, out))


def blend_root(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Root samples (..., 8) from a to b by t: positions, velocities, length and angle lerp; the direction by its
    angle."""
    t = np.broadcast_to(np.asarray(t, dtype=float), a.shape[:-1])[..., None]
    out = _lerp(a, b, t)
    ang_a = np.arctan2(a[..., R_DIR[0]], a[..., R_DIR[1]])
    ang_b = np.arctan2(b[..., R_DIR[0]], b[..., R_DIR[1]])
    ang = ang_a + t[..., 0] * (np.mod(ang_b - ang_a + np.pi, 2 * np.pi) - np.pi)
    out[..., R_DIR[0]], out[..., R_DIR[1]] = np.sin(ang), np.cos(ang)
    return np.where(t >= 1.0, b, np.where(t <= 0.0, a, out))


def deviation(s: Series) -> Series:
    """A series minus its own mean over the samples: what an additive series layer adds."""
    return Series(s.root - s.root.mean(axis=0), s.keys - s.keys.mean(axis=0))


# ---------------------------------------------------------------------------------------------- mixing


@dataclass
class Layer:
    """One behaviour's contribution to :func:`mix`.

    ``priorities`` (12,) per channel in :data:`CHANNELS` order, ``-inf`` where the layer does not own it;
    ``gains`` (12,) scale the additive ``offset`` (3, root space: x, y, z; the root channel takes x, z) and
    the additive ``delta`` series. ``series`` None makes a purely additive layer.
    """

    name: str
    series: Series | None
    weight: float = 1.0
    priorities: np.ndarray = field(default_factory=lambda: np.full(N_CHANNELS, -np.inf))
    offset: np.ndarray | None = None
    gains: np.ndarray = field(default_factory=lambda: np.zeros(N_CHANNELS))
    delta: Series | None = None


def _plan(pri: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[tuple[int, np.ndarray | slice], ...]]:
    """What :func:`mix` derives from the owners' priorities (L, 12), cached by their values (the masks change only on
    reload).

    Returns the channels owned by any layer (12,), the stacking order per channel (L, 12), and for the
    nothing-ramping case the key-joint channels each layer tops, as (layer, channels) pairs.
    """
    key = (pri.shape, pri.tobytes())
    hit = _PLANS.get(key)
    if hit is not None:
        return hit
    owned_any = np.any(np.isfinite(pri), axis=0) if len(pri) else np.zeros(N_CHANNELS, bool)
    order = np.argsort(np.where(np.isfinite(pri), pri, -np.inf), axis=0, kind="stable")  # (L, 12)
    top = (
        len(pri) - 1 - np.argmax(pri[::-1], axis=0) if len(pri) else np.zeros(N_CHANNELS, int)
    )  # ties go to the later layer
    groups = []
    for layer in dict.fromkeys(top[1:].tolist()):
        ch = np.flatnonzero(top[1:] == layer)
        groups.append((layer, slice(int(ch[0]), int(ch[-1]) + 1) if ch[-1] - ch[0] + 1 == len(ch) else ch))
    if len(_PLANS) > 256:
        _PLANS.clear()
    _PLANS[key] = hit = (owned_any, order, (int(top[0]) if len(pri) else 0, tuple(groups)))
    return hit


_PLANS: dict = {}


def mix(layers: list[Layer], base: Series | None = None) -> Series:
    """Combine layers into one series (pure).

    Override + blend: per channel, owners are stacked by ascending priority (ties: list order, later on
    top); the lowest owner is taken whole, every higher one is blended over the stack by its weight, so a
    weight-1 owner overrides and a ramping one transitions. Channels nobody owns come from ``base``
    (an error if it is None). Additive: each layer's ``weight * gains[c] * offset`` is added to the
    positions of channel c, and ``weight * gains[c] * delta`` to its values (axes re-orthonormalised).
    """
    owners = [ly for ly in layers if ly.series is not None]
    pri = np.array([ly.priorities for ly in owners], dtype=float).reshape(len(owners), N_CHANNELS)
    owned_any, order, (top_root, top_keys) = _plan(pri)
    if base is None and not owned_any.all():
        raise ValueError(
            f"channels {[c for c, o in zip(CHANNELS, owned_any, strict=True) if not o]} are owned by no layer and no "
            "base series is given"
        )
    if owners:
        weights = [min(max(float(ly.weight), 0.0), 1.0) for ly in owners]
        if base is None and min(weights) >= 1.0:  # nothing ramping: each channel from its top owner
            acc_keys = np.empty((FUTURE_SAMPLES, len(KEY_JOINTS), 12))
            for layer, ch in top_keys:
                acc_keys[:, ch] = owners[layer].series.keys[:, ch]
            return _add_offsets(layers, Series(owners[top_root].series.root.copy(), acc_keys))
        weights = np.array(weights)
        roots = np.array([ly.series.root for ly in owners])  # (L, 7, 8)
        keys = np.array([ly.series.keys for ly in owners])  # (L, 7, 11, 12)
        ch = np.arange(len(KEY_JOINTS))
        if base is None:  # channel-first keys (11, 7, 12) while mixing
            acc_root, acc_keys, have = (
                roots[order[0, 0]].copy(),
                keys[order[0, 1:], :, ch].copy(),
                np.zeros(N_CHANNELS, bool),
            )
        else:
            acc_root, acc_keys, have = base.root.copy(), np.swapaxes(base.keys, 0, 1).copy(), np.ones(N_CHANNELS, bool)
        for r in range(len(owners)):
            idx = order[r]
            owned = np.isfinite(pri[idx, _ALL_CHANNELS])
            w = np.where(owned, np.where(have, weights[idx], 1.0), 0.0)
            have |= owned
            if w[0] >= 1.0:
                acc_root = roots[idx[0]].copy()
            elif w[0] > 0.0:
                acc_root = blend_root(acc_root, roots[idx[0]], w[0])
            wk = w[1:]
            full, part = wk >= 1.0, (wk > 0.0) & (wk < 1.0)
            if full.any():
                acc_keys[full] = keys[idx[1:][full], :, ch[full]]
            if part.any():
                acc_keys[part] = blend_keys(acc_keys[part], keys[idx[1:][part], :, ch[part]], wk[part][:, None])
        acc_keys = np.swapaxes(acc_keys, 0, 1).copy()
        out = Series(acc_root, acc_keys)
    else:
        out = base.copy()
    return _add_offsets(layers, out)


_ALL_CHANNELS = np.arange(N_CHANNELS)


def _add_offsets(layers: list[Layer], out: Series) -> Series:
    """The additive part of :func:`mix`: offsets on positions and delta series, scaled by weight and gains (in
    place)."""
    for ly in layers:
        if (ly.offset is None or not ly.offset.any()) and ly.delta is None:  # a zero offset adds nothing
            continue
        g = ly.weight * np.asarray(ly.gains, dtype=float)
        if not g.any():
            continue
        if ly.offset is not None:
            off = np.asarray(ly.offset, dtype=float)
            out.root[:, R_POS] += g[0] * off[[0, 2]]
            out.keys[..., POS] += g[None, 1:, None] * off
        if ly.delta is not None:
            if g[0]:
                out.root += g[0] * ly.delta.root
                d = np.hypot(out.root[:, R_DIR[0]], out.root[:, R_DIR[1]])[:, None]
                out.root[:, R_DIR] /= np.maximum(d, 1e-12)
            sel = np.flatnonzero(g[1:])
            k = out.keys[:, sel] + g[1:][sel, None] * ly.delta.keys[:, sel]
            k[..., FWD], k[..., UP] = orthonormalize(k[..., FWD], k[..., UP])
            out.keys[:, sel] = k
    return out


# ---------------------------------------------------------------------------------------------- config


class LayerConfigError(ValueError):
    """A bad layer config; the message names the file and the key."""

    def __init__(self, path: str | Path, key: str, reason: str):
        self.path, self.key, self.reason = str(path), key, reason
        super().__init__(f"{path}: {key}: {reason}" if key else f"{path}: {reason}")


@dataclass(frozen=True)
class BehaviourConfig:
    """Layer mask of one behaviour: priorities (12,) with -inf where not owned, additive gains (12,), ramps in
    frames."""

    name: str
    priorities: np.ndarray
    gains: np.ndarray
    blend_in: float
    blend_out: float
    mode: str = "override"
    module: str = ""  # which control module makes the series (MODULES); "" for behaviours with one


@dataclass(frozen=True)
class LayerConfig:
    behaviours: dict[str, BehaviourConfig]
    path: str = ""
    mtime_ns: int = 0

    def module(self, name: str) -> str:
        """The module chosen for behaviour ``name`` (its MODULES default when the config does not say)."""
        b = self.behaviours.get(name)
        return (b.module if b is not None and b.module else "") or MODULES[name][0]

    def behaviour(self, name: str) -> BehaviourConfig:
        try:
            return self.behaviours[name]
        except KeyError:
            raise LayerConfigError(
                self.path, name, f"unknown behaviour (the config has {sorted(self.behaviours)})"
            ) from None


_BEHAVIOUR_KEYS = ("priority", "gains", "blend_in", "blend_out", "mode", "module")


def _finite(v: int | float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an int too large for a float (tomllib reads integers of any size)
        return False


def _number(path: Path, key: str, v, minimum: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not _finite(v):
        raise LayerConfigError(path, key, f"expected a finite number, got {str(v)[:40]}")
    if minimum is not None and v < minimum:
        raise LayerConfigError(path, key, f"must be >= {minimum}, got {v!r}")
    return float(v)


def _channel_table(path: Path, key: str, table, fill: float) -> np.ndarray:
    """Per-channel values from {group or channel: value}; 'all' first, then groups, then single channels."""
    if not isinstance(table, dict):
        raise LayerConfigError(path, key, f"expected a table of channel groups or channels, got {table!r}")
    out = np.full(N_CHANNELS, fill)

    def rank(name: str) -> int:
        return 0 if name == "all" else 1 if name in GROUPS else 2

    for name in sorted(table, key=rank):
        if name not in GROUPS and name not in CHANNELS:
            raise LayerConfigError(
                path,
                f"{key}.{name}",
                f"unknown channel group or channel (groups: {list(GROUPS)}; channels: {list(CHANNELS)})",
            )
        value = _number(path, f"{key}.{name}", table[name])
        for c in GROUPS.get(name, (name,)):
            out[CHANNELS.index(c)] = value
    return out


def _module(path: Path, name: str, value) -> str:
    if value == "":
        return ""
    if name not in MODULES:
        raise LayerConfigError(path, f"{name}.module", f"only {', '.join(MODULES)} choose a module")
    if value not in MODULES[name]:
        raise LayerConfigError(path, f"{name}.module", f"expected one of {list(MODULES[name])}, got {value!r}")
    return value


def parse_config(data: dict, path: str | Path = "<memory>", mtime_ns: int = 0) -> LayerConfig:
    """Validate a parsed TOML document: ``[defaults]`` (blend_in, blend_out) and one table per behaviour."""
    path = Path(path) if path != "<memory>" else path
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise LayerConfigError(path, "defaults", "expected a table")
    for k in defaults:
        if k not in ("blend_in", "blend_out"):
            raise LayerConfigError(path, f"defaults.{k}", "unknown key (expected blend_in, blend_out)")
    d_in = _number(path, "defaults.blend_in", defaults.get("blend_in", 6), 0.0)
    d_out = _number(path, "defaults.blend_out", defaults.get("blend_out", 6), 0.0)
    behaviours = {}
    for name, table in data.items():
        if name == "defaults":
            continue
        if not isinstance(table, dict):
            raise LayerConfigError(path, name, f"expected a behaviour table, got {table!r}")
        for k in table:
            if k not in _BEHAVIOUR_KEYS:
                raise LayerConfigError(path, f"{name}.{k}", f"unknown key (expected one of {list(_BEHAVIOUR_KEYS)})")
        mode = table.get("mode", "override")
        if mode not in MODES:
            raise LayerConfigError(path, f"{name}.mode", f"expected one of {list(MODES)}, got {mode!r}")
        behaviours[name] = BehaviourConfig(
            name=name,
            priorities=_channel_table(path, f"{name}.priority", table.get("priority", {}), -np.inf),
            gains=_channel_table(path, f"{name}.gains", table.get("gains", {}), 0.0),
            blend_in=_number(path, f"{name}.blend_in", table.get("blend_in", d_in), 0.0),
            blend_out=_number(path, f"{name}.blend_out", table.get("blend_out", d_out), 0.0),
            mode=mode,
            module=_module(path, name, table.get("module", "")),
        )
    return LayerConfig(behaviours, str(path), mtime_ns)


def load_config(path: str | Path | None = None) -> LayerConfig:
    """The layer masks of ``path``, default the user folder's layers.toml or the shipped one
    (:func:`fightdemo.resources.layers_path`)."""
    path = resources.layers_path(path)
    try:
        mtime = os.stat(path).st_mtime_ns
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise LayerConfigError(path, "", f"cannot read file: {e.strerror or e}") from e
    except ValueError as e:  # TOMLDecodeError, UnicodeDecodeError, or an integer of over 4300 digits
        raise LayerConfigError(path, "", f"invalid TOML: {str(e)[:200]}") from e
    return parse_config(data, path, mtime)


def reload_if_changed(config: LayerConfig) -> LayerConfig:
    """The config re-read from its file when the file's mtime changed, else the same object.

    A broken edit raises :class:`LayerConfigError`; a running game should catch it, show it and keep the old config.
    """
    try:
        mtime = os.stat(config.path).st_mtime_ns
    except OSError as e:
        raise LayerConfigError(config.path, "", f"cannot read file: {e.strerror or e}") from e
    return config if mtime == config.mtime_ns else load_config(config.path)


# ---------------------------------------------------------------------------------------------- blend ramps


@dataclass(frozen=True)
class BlendState:
    """Blend weight per behaviour still on screen (active, or blending out), in activation order."""

    weights: dict[str, float] = field(default_factory=dict)
    active: tuple[str, ...] = ()


def step_blend(state: BlendState, active: Iterable[str], dt: float, config: LayerConfig) -> BlendState:
    """Advance the ramps by dt: active behaviours rise to 1 over blend_in frames, the others fall to 0 over
    blend_out."""
    active = tuple(dict.fromkeys(active))
    if active == state.active and tuple(state.weights) == active and all(w == 1.0 for w in state.weights.values()):
        return state  # every active behaviour at full weight and nothing fading out: the ramps stay where they are
    weights = dict(state.weights)
    for name in active:
        weights.setdefault(name, 0.0)
    out = {}
    known = config.behaviours
    for name, w in weights.items():
        b = known.get(name) or config.behaviour(name)  # the lookup that raises names the unknown behaviour
        on = name in active
        frames = b.blend_in if on else b.blend_out
        step = math.inf if frames <= 0 else dt * FPS / frames
        w = w + step if on else w - step
        w = 1.0 if w >= 1.0 - 1e-9 else 0.0 if w <= 1e-9 else w
        if w > 0.0:
            out[name] = w
    return evolve(state, weights=out, active=active)


_UNOWNED = np.full(N_CHANNELS, -np.inf)
_UNOWNED.flags.writeable = False


def make_layer(
    config: LayerConfig, name: str, series: Series, weight: float = 1.0, offset: np.ndarray | None = None
) -> Layer:
    """A :class:`Layer` with the behaviour's mask from the config; additive-mode behaviours add ``series`` as a
    delta."""
    b = config.behaviour(name)
    if b.mode == "additive":
        return Layer(name, None, weight, _UNOWNED, offset, b.gains, series)
    return Layer(name, series, weight, b.priorities, offset, b.gains)


def layers_from_state(
    state: BlendState,
    series: Mapping[str, Series],
    config: LayerConfig,
    offsets: Mapping[str, np.ndarray] | None = None,
) -> list[Layer]:
    """Layers for every weighted behaviour that has a series this step (a module that produced none is left out)."""
    offsets = offsets or {}
    return [make_layer(config, n, series[n], w, offsets.get(n)) for n, w in state.weights.items() if n in series]


class _Stack(NamedTuple):
    """What :func:`mix_fighters` derives from a fighter's weighted behaviours (by name, in order), cached: their
    priorities (L, 12) and gains (L, 12), whether the compiled mix takes them (no additive-mode layer, every channel
    owned), and the layers read when nothing ramps (the top owners)."""

    pri: np.ndarray
    gains: np.ndarray
    compiled: bool
    tops: tuple[int, ...]


def _stack(names: tuple[str, ...], config: LayerConfig) -> _Stack:
    """The :class:`_Stack` of behaviours ``names`` under ``config``, cached by the config object and the names."""
    key = (id(config), names)
    hit = _STACKS.get(key)
    if hit is not None and hit[0] is config:
        return hit[1]
    bs = [config.behaviour(n) for n in names]
    pri = np.array([b.priorities for b in bs], dtype=float).reshape(len(bs), N_CHANNELS)
    gains = np.array([b.gains for b in bs], dtype=float).reshape(len(bs), N_CHANNELS)
    owned_any, _, (top_root, top_keys) = _plan(pri)
    compiled = bool(len(bs)) and all(b.mode == "override" for b in bs) and bool(owned_any.all())
    st = _Stack(pri, gains, compiled, tuple(sorted({top_root, *(layer for layer, _ in top_keys)})))
    if len(_STACKS) > 256:
        _STACKS.clear()
    _STACKS[key] = (config, st)
    return st


_STACKS: dict = {}
_NO_ANGLES = np.zeros((1, 1, 1))  # mix_many's angles when no fighter ramps (never read then)


class _Row(NamedTuple):
    """One fighter of :func:`mix_fighters`' compiled call: its index, behaviours, stack, weights as given and clamped
    to 0..1, whether all are 1, and the layers whose series the mix reads."""

    fighter: int
    names: tuple[str, ...]
    stack: _Stack
    raw: list[float]
    clamped: list[float]
    full: bool
    read: Iterable[int]


def mix_fighters(
    blends: Sequence[BlendState],
    series: Sequence[Mapping[str, Series]],
    offsets: Sequence[Mapping[str, np.ndarray | None]],
    config: LayerConfig,
) -> list[Series]:
    """``mix(layers_from_state(blend, series, config, offsets))`` of every fighter, bit for bit, the override layers of
    all of them in one compiled call (:func:`fightdemo.kernels.layering.mix_many`, which takes the directions' angles
    from numpy's arctan2 here); a fighter with an additive-mode layer (or a channel nobody owns), or whose root ramps
    over a root that is itself a blend, takes :func:`mix`. Series that no channel reads (a weight-1 layer below
    another on every channel) are not made: a :class:`LazySeries` stays unmade, as in :func:`mix`."""
    rows, out = [], [None] * len(blends)
    for k, (b, sr) in enumerate(zip(blends, series, strict=True)):
        names = tuple(n for n in b.weights if n in sr)
        st = _stack(names, config)
        if not st.compiled:
            out[k] = mix(layers_from_state(b, sr, config, offsets[k]))
            continue
        raw = [b.weights[n] for n in names]
        clamped = [min(max(float(w), 0.0), 1.0) for w in raw]
        full = min(clamped) >= 1.0
        rows.append(_Row(k, names, st, raw, clamped, full, st.tops if full else range(len(names))))
    if not rows:
        return out
    nf, nl = len(rows), max(len(r.names) for r in rows)
    roots, keys = np.zeros((nf, nl) + _SERIES_ROOT), np.empty((nf, nl) + _SERIES_KEYS)
    counts, weights, layer_w = np.zeros(nf, np.int64), np.zeros((nf, nl)), np.zeros((nf, nl))
    pri, gains, offs = np.full((nf, nl, N_CHANNELS), -np.inf), np.zeros((nf, nl, N_CHANNELS)), np.zeros((nf, nl, 3))
    for i, r in enumerate(rows):
        n, sr, of = len(r.names), series[r.fighter], offsets[r.fighter]
        counts[i], weights[i, :n], layer_w[i, :n], pri[i, :n], gains[i, :n] = (
            n,
            r.clamped,
            r.raw,
            r.stack.pri,
            r.stack.gains,
        )
        for j in r.read:
            s = sr[r.names[j]]
            roots[i, j], keys[i, j] = s.root, s.keys
        for j, name in enumerate(r.names):
            o = of.get(name)
            if o is not None:
                offs[i, j] = o
    full = np.array([r.full for r in rows])
    # blend_root's angles (numpy's arctan2, as mix takes them), read only where something ramps
    angles = _NO_ANGLES if full.all() else np.arctan2(roots[..., _DX], roots[..., _DZ])
    out_root, out_keys, redo = np.empty((nf,) + _SERIES_ROOT), np.empty((nf,) + _SERIES_KEYS), np.zeros(nf, bool)
    kernels.layering.mix_many(
        roots,
        keys,
        counts,
        full,
        weights,
        pri,
        layer_w,
        gains,
        offs,
        angles,
        _POS_S.start,
        _POS_S.start + 1,
        _DX,
        _DZ,
        out_root,
        out_keys,
        redo,
    )
    for i, r in enumerate(rows):
        k = r.fighter
        out[k] = (
            mix(layers_from_state(blends[k], series[k], config, offsets[k]))
            if redo[i]
            else Series(out_root[i], out_keys[i])
        )
    return out


# ---------------------------------------------------------------------------------------------- full series


def history_in_root_space(
    root_pos: np.ndarray,
    root_yaw: np.ndarray,
    root_vel: np.ndarray,
    length: np.ndarray,
    keys: np.ndarray | None,
    origin: np.ndarray,
    yaw: float | np.ndarray,
    length_now: float | np.ndarray,
    to_root: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """World-space samples (N, ...) into the root space (origin, yaw): root (N, 8) and keys (N, 11, 12) (None without
    keys).

    ``root_yaw`` unwrapped radians, ``length`` the path length travelled so far; ``keys`` world POS/FWD/UP/VEL.
    With a leading batch axis on every argument (origin (B, 3), yaw and length_now (B,)), B fighters at once.
    ``to_root``: ``rotmat.yaw_matrices(yaw)`` when the caller has it already (the step converts several sample sets
    into the same root spaces).
    """
    yaw = np.asarray(yaw, dtype=float)
    if to_root is None:
        to_root = rotmat.yaw_matrices(yaw)  # rows @ R = rows rotated by -yaw
    origin = np.asarray(origin, dtype=float)[..., None, :]
    rel = (root_pos - origin) @ to_root
    vel = root_vel @ to_root
    ang = root_yaw - yaw[..., None]
    root = np.empty(rel.shape[:-1] + (len(_ROOT_FIELDS),))
    root[..., _POS_S] = rel[..., 0::2]
    root[..., _DX], root[..., _DZ] = np.sin(ang), np.cos(ang)
    root[..., _VEL_S] = vel[..., 0::2]
    root[..., R_LEN] = length - np.asarray(length_now, dtype=float)[..., None]
    root[..., R_ANG] = ang
    if keys is None:
        return root, None
    k = np.array(keys, dtype=float).reshape(keys.shape[:-1] + (4, 3))
    k[..., 0, :] -= origin[..., None, :]
    rows = k.reshape(yaw.shape + (-1, 3))  # one product per root space
    return root, (rows @ to_root).reshape(keys.shape)
