"""Named layouts of every network input and output vector.

A :class:`Layout` is an ordered list of named slices, each with a shape and field
names for its last axis. Training writes it into the model's sidecar, export copies it,
the runtime checks it against the code's own layout: nothing else indexes vectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fightdemo.skeleton import CANONICAL, CONTACT_JOINTS, KEY_JOINTS

FPS = 30
WINDOW_STEP = 5  # frames between control-series samples
WINDOW_SAMPLES = 13  # -30 .. +30 frames, every 5
FUTURE_SAMPLES = 7  # 0 .. +30 frames
PRESENT = 6  # index of the present sample inside the 13

ROOT_FIELDS = ("px", "pz", "dx", "dz", "vx", "vz", "length", "angle")
JOINT_FIELDS = ("px", "py", "pz", "fx", "fy", "fz", "ux", "uy", "uz", "vx", "vy", "vz")
POS, FWD, UP, VEL = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)


@dataclass(frozen=True)
class Part:
    name: str
    shape: tuple[int, ...]
    fields: tuple[str, ...]
    start: int = 0
    size: int = field(init=False, repr=False, compare=False)  # derived once: the runtime reads them every step
    stop: int = field(init=False, repr=False, compare=False)
    slice: slice = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        size = math.prod(self.shape)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "stop", self.start + size)
        object.__setattr__(self, "slice", slice(self.start, self.start + size))


@dataclass(frozen=True)
class Layout:
    name: str
    parts: tuple[Part, ...] = field(default_factory=tuple)
    by_name: dict[str, Part] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "by_name", {p.name: p for p in self.parts})

    @staticmethod
    def of(name: str, *parts: tuple[str, tuple[int, ...], tuple[str, ...]]) -> Layout:
        placed, start = [], 0
        for pname, shape, fields in parts:
            if shape[-1] != len(fields):
                raise ValueError(f"{name}.{pname}: last axis {shape[-1]} != {len(fields)} field names")
            p = Part(pname, tuple(shape), tuple(fields), start)
            placed.append(p)
            start = p.stop
        return Layout(name, tuple(placed))

    @property
    def size(self) -> int:
        return self.parts[-1].stop if self.parts else 0

    def part(self, name: str) -> Part:
        p = self.by_name.get(name)
        if p is not None:
            return p
        raise KeyError(f"layout {self.name!r} has no part {name!r} (has {[p.name for p in self.parts]})")

    def get(self, vec: np.ndarray, name: str) -> np.ndarray:
        """View of part ``name`` in ``vec`` (..., size), reshaped to (..., *shape)."""
        p = self.part(name)
        return vec[..., p.slice].reshape(vec.shape[:-1] + p.shape)

    def set(self, vec: np.ndarray, name: str, value: np.ndarray) -> None:
        p = self.part(name)
        vec[..., p.slice] = np.reshape(value, vec.shape[:-1] + (p.size,))

    def empty(self, batch: tuple[int, ...] = (), dtype=np.float32) -> np.ndarray:
        return np.zeros(batch + (self.size,), dtype=dtype)

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "size": self.size,
            "parts": [
                {"name": p.name, "start": p.start, "shape": list(p.shape), "fields": list(p.fields)} for p in self.parts
            ],
        }

    @staticmethod
    def from_json(d: dict) -> Layout:
        return Layout.of(d["name"], *[(p["name"], tuple(p["shape"]), tuple(p["fields"])) for p in d["parts"]])

    def describe(self) -> str:
        return "\n".join(
            f"{self.name}.{p.name:<14} [{p.start:>5}:{p.stop:<5}] shape={p.shape} fields={','.join(p.fields)}"
            for p in self.parts
        )


N_KEYS = len(KEY_JOINTS)
N_JOINTS = len(CANONICAL.names)

GENERATOR_INPUT = Layout.of(
    "generator_input",
    ("control_root", (WINDOW_SAMPLES, len(ROOT_FIELDS)), ROOT_FIELDS),
    ("control_keys", (WINDOW_SAMPLES, N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("pose", (N_JOINTS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("gating", (FUTURE_SAMPLES, N_KEYS), KEY_JOINTS),
)

GENERATOR_OUTPUT = Layout.of(
    "generator_output",
    ("pose", (N_JOINTS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("contacts", (len(CONTACT_JOINTS),), CONTACT_JOINTS),
    ("root_update", (3,), ("dx", "dz", "dyaw")),
)

PHASE_FEET = ("Foot_L", "Foot_R")
PHASE_FIELDS = ("sin", "cos")

# Locomotion module (paper appendix A.1): root trajectory control, key-joint motion state and the
# feet's local motion phases (gating input) -> future control series of the next frame + phase update.
LOCOMOTION_INPUT = Layout.of(
    "locomotion_input",
    ("trajectory", (WINDOW_SAMPLES, len(ROOT_FIELDS)), ROOT_FIELDS),
    ("state", (N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("phases", (WINDOW_SAMPLES, len(PHASE_FEET), 2), PHASE_FIELDS),
)

LOCOMOTION_OUTPUT = Layout.of(
    "locomotion_output",
    ("control_root", (FUTURE_SAMPLES, len(ROOT_FIELDS)), ROOT_FIELDS),
    ("control_keys", (FUTURE_SAMPLES, N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("phases", (FUTURE_SAMPLES, len(PHASE_FEET), 2), PHASE_FIELDS),
    ("phase_delta", (FUTURE_SAMPLES, len(PHASE_FEET)), PHASE_FEET),
)

STRIKING_LIMBS = ("Hand_L", "Hand_R", "Foot_L", "Foot_R")
OPPONENT_ROOT_FIELDS = ("px", "pz", "dx", "dz", "vx", "vz")

# Avoidance module (paper appendix A.4): the opponent's future control series, the defender's key-joint pose and
# the distances from the opponent's hands and feet (each future sample) to the defender's key joints, all in the
# defender's root space; gating on the opponent's future key-joint speeds -> the defender's future series in the
# redirected space T_B^A (origin at the opponent's root, forward from the opponent to the defender).
AVOIDANCE_INPUT = Layout.of(
    "avoidance_input",
    ("opponent_root", (FUTURE_SAMPLES, len(ROOT_FIELDS)), ROOT_FIELDS),
    ("opponent_keys", (FUTURE_SAMPLES, N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("pose", (N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("distances", (FUTURE_SAMPLES, len(STRIKING_LIMBS), N_KEYS), KEY_JOINTS),
    ("gating", (FUTURE_SAMPLES, N_KEYS), KEY_JOINTS),
)

# Targeting module (paper appendix A.3): the strike's own future series (attacker's root space), the opponent's
# key-joint positions and root; gating on the strike's future key-joint speeds -> a score per aim (game.aims): the
# opponent's head, chest or hips, pushed deeper along the line of the strike and sideways. The game aims the strike
# at the best-scored one, picked at the launch, and bends it there with the analytic redirect's arithmetic.
TARGETING_INPUT = Layout.of(
    "targeting_input",
    ("control_root", (FUTURE_SAMPLES, len(ROOT_FIELDS)), ROOT_FIELDS),
    ("control_keys", (FUTURE_SAMPLES, N_KEYS, len(JOINT_FIELDS)), JOINT_FIELDS),
    ("opponent_keys", (N_KEYS, 3), ("px", "py", "pz")),
    ("opponent_root", (len(OPPONENT_ROOT_FIELDS),), OPPONENT_ROOT_FIELDS),
    ("gating", (FUTURE_SAMPLES, N_KEYS), KEY_JOINTS),
)

# The avoidance network scores the escapes (game.escapes: dodge, block, parry and step windows of the clip database)
# and the game plays the best: one score per slot, regressed onto each escape's score found by search in the game
# (game.escape_search; unused slots at ESCAPE_FLOOR). A regression onto the series averaged the left, right and back
# escapes of similar inputs into one that escaped nowhere.
ESCAPE_SLOTS = 384
ESCAPE_FLOOR = -0.5  # the score of an unused slot (an escape that touches scores its clearance, at least -0.3)
AVOIDANCE_OUTPUT = Layout.of(
    "avoidance_output", ("escape", (ESCAPE_SLOTS,), tuple(f"e{i}" for i in range(ESCAPE_SLOTS)))
)
AIM_JOINTS = ("Head", "Chest", "Hips")  # the opponent's joints an aim starts from (the analytic redirect's targets)
AIM_DEPTHS = (-0.15, 0.0, 0.2, 0.4)  # metres further along the line from the attacker (past its overshoot)
AIM_LATERALS = (-0.2, 0.0, 0.2)  # metres sideways
AIM_NAMES = tuple(f"{j}_d{d:+.2f}_l{w:+.2f}" for j in AIM_JOINTS for d in AIM_DEPTHS for w in AIM_LATERALS)
TARGETING_OUTPUT = Layout.of("targeting_output", ("aim", (len(AIM_NAMES),), AIM_NAMES))

LAYOUTS = {
    lay.name: lay
    for lay in (
        GENERATOR_INPUT,
        GENERATOR_OUTPUT,
        LOCOMOTION_INPUT,
        LOCOMOTION_OUTPUT,
        AVOIDANCE_INPUT,
        AVOIDANCE_OUTPUT,
        TARGETING_INPUT,
        TARGETING_OUTPUT,
    )
}


@dataclass(frozen=True)
class Network:
    """A trainable network: its input and output layouts and the input part that feeds the gating network."""

    name: str
    input: Layout
    output: Layout
    gating: str


NETWORKS = {
    "generator": Network("generator", GENERATOR_INPUT, GENERATOR_OUTPUT, "gating"),
    "locomotion": Network("locomotion", LOCOMOTION_INPUT, LOCOMOTION_OUTPUT, "phases"),
    "avoidance": Network("avoidance", AVOIDANCE_INPUT, AVOIDANCE_OUTPUT, "gating"),
    "targeting": Network("targeting", TARGETING_INPUT, TARGETING_OUTPUT, "gating"),
}
DEFAULT_NETWORK = "generator"  # what a dataset, checkpoint or sidecar that names no network is for


def get_network(name: str) -> Network:
    """``NETWORKS[name]``, or a ValueError naming the known networks."""
    try:
        return NETWORKS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown network {name!r} (known: {', '.join(NETWORKS)})") from None


def layout_mismatch(expected: Layout, found: dict) -> str | None:
    """Human-readable difference between the code's layout and one read from a sidecar, or None."""
    mine = expected.to_json()
    if mine == found:
        return None
    if found.get("size") != mine["size"]:
        return f"{expected.name}: size {found.get('size')} in file, {mine['size']} in code"
    parts = found.get("parts")
    parts = parts if isinstance(parts, list) else []
    theirs = {p["name"]: p for p in parts if isinstance(p, dict) and isinstance(p.get("name"), str)}
    for p in mine["parts"]:
        q = theirs.get(p["name"])
        if q is None:
            return f"{expected.name}: part {p['name']!r} missing from file"
        if q != p:
            return (
                f"{expected.name}.{p['name']}: file has start={q.get('start')} shape={q.get('shape')}, "
                f"code has start={p['start']} shape={p['shape']}"
            )
    return f"{expected.name}: parts differ ({list(theirs)})"
