"""One fighter's input for one 30 Hz simulation step, and the helpers every backend shares.

Mapping (paper section 8, Fig. 6): the left stick moves the fighter (tilting strafes without turning; the
game integrates the stick's rotation to turn), pressing the left stick sprints, A punches, X kicks,
B launches the signature move, Y tries to avoid, the triggers launch the advanced attacks and the right
stick steers a vector that is layered additively onto selected motion channels.

Attacks launch on the step a button goes down, not while it is held: :func:`pressed` turns the previous
and the current :class:`Command` into those edges.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, fields
from itertools import compress

STICK_DEADZONE = 0.15  # radial, as a fraction of full tilt; worn Sony/Xbox sticks rest within ~0.1
TRIGGER_THRESHOLD = 0.5  # analog trigger value past which the advanced attack counts as pressed

# The on/off inputs of a Command, in a fixed order (scripts and edge detection use these names).
BUTTONS = ("punch", "kick", "signature", "avoid", "advanced_l", "advanced_r", "sprint", "pause")
_BUTTON_STATES = operator.attrgetter(*BUTTONS)  # a Command's (or Pressed's) on/off inputs as a tuple, in BUTTONS order


def _check_axis(name: str, value: tuple[float, float]) -> None:
    if len(value) != 2 or not all(-1.0 <= v <= 1.0 for v in value):
        raise ValueError(f"Command.{name} must be two numbers in [-1, 1], got {value!r}")


@dataclass(frozen=True)
class Command:
    """What one fighter asks for at one step; ``connected=False`` means the device is gone (input frozen).

    ``move``: left stick, x right / y forward, deadzone applied. ``aim``: right stick, the additive offset.
    ``trigger_l``/``trigger_r``: analog triggers in [0, 1]; ``advanced_l``/``advanced_r`` are the same past
    :data:`TRIGGER_THRESHOLD`. ``ai``: the source hands this fighter to the opponent AI (scripts set it).
    """

    move: tuple[float, float] = (0.0, 0.0)
    sprint: bool = False
    aim: tuple[float, float] = (0.0, 0.0)
    punch: bool = False  # A / cross
    kick: bool = False  # X / square
    signature: bool = False  # B / circle
    avoid: bool = False  # Y / triangle
    advanced_l: bool = False
    advanced_r: bool = False
    trigger_l: float = 0.0
    trigger_r: float = 0.0
    pause: bool = False
    connected: bool = True
    ai: bool = False

    def __post_init__(self) -> None:
        _check_axis("move", self.move)
        _check_axis("aim", self.aim)
        for name in ("trigger_l", "trigger_r"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"Command.{name} must be in [0, 1], got {getattr(self, name)!r}")

    @classmethod
    def idle(cls, connected: bool = True) -> Command:
        """Neutral input: sticks centred, nothing pressed. ``connected=False`` marks a vanished device."""
        return cls(connected=connected)

    def buttons(self) -> frozenset[str]:
        """Names (from :data:`BUTTONS`) of the on/off inputs that are down."""
        return frozenset(compress(BUTTONS, _BUTTON_STATES(self)))


@dataclass(frozen=True)
class Pressed:
    """Buttons that went down this step (were up, or absent, the step before)."""

    punch: bool = False
    kick: bool = False
    signature: bool = False
    avoid: bool = False
    advanced_l: bool = False
    advanced_r: bool = False
    sprint: bool = False
    pause: bool = False

    def any(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self))

    def names(self) -> frozenset[str]:
        return frozenset(f.name for f in fields(self) if getattr(self, f.name))


def pressed(previous: Command | None, current: Command) -> Pressed:
    """Press edges between two consecutive steps' commands.

    No previous command, or a disconnected one, counts as all-up, so a button held while a pad
    reconnects fires once. A disconnected current command presses nothing (its input is frozen).
    """
    if not current.connected:
        return Pressed()
    now = _BUTTON_STATES(current)
    if not any(now):  # the usual step: nothing down, nothing pressed (one shared, immutable Pressed)
        return NOTHING_PRESSED
    if previous is None or not previous.connected:
        return Pressed(*(bool(n) for n in now))
    return Pressed(*(bool(n) and not b for n, b in zip(now, _BUTTON_STATES(previous), strict=True)))


NOTHING_PRESSED = Pressed()
assert tuple(f.name for f in fields(Pressed)) == BUTTONS  # pressed() fills Pressed positionally


def apply_deadzone(x: float, y: float, deadzone: float = STICK_DEADZONE) -> tuple[float, float]:
    """Radial deadzone with rescaling, clamped to the unit disc.

    Inside ``deadzone`` the stick reads (0, 0); beyond it the magnitude ramps from 0 to 1 so small
    tilts stay available (no jump at the edge). Square-gated corners (|v| up to sqrt 2) clamp to 1.
    """
    m = math.hypot(x, y)
    if m <= deadzone or m == 0.0:
        return (0.0, 0.0)
    scale = (min(m, 1.0) - deadzone) / (1.0 - deadzone) / m
    return (max(-1.0, min(1.0, x * scale)), max(-1.0, min(1.0, y * scale)))


def clamp01(v: float) -> float:
    return 0.0 if v <= 0.0 else 1.0 if v >= 1.0 else float(v)
