"""Gamepads through glfw's gamepad API: state -> Command, two hot-plug slots, the SDL mapping database.

glfw remaps any joystick with an SDL_GameControllerDB mapping to an Xbox-style layout
(``glfw.get_gamepad_state(jid)``: 15 ``buttons``, 6 ``axes`` = left x, left y (down positive),
right x, right y, left trigger, right trigger, triggers -1 released .. 1 full). It has a built-in copy
of the community database; :func:`load_mappings` adds ``assets/gamepads/gamecontrollerdb.txt`` on top
(call it after ``glfw.init()``: glfw needs to be initialised and resets the list on terminate).

Functions take the state object duck-typed (``.buttons``, ``.axes``), so tests pass :class:`GamepadState`
without a window; :class:`GamepadSlots` takes the three glfw joystick functions as arguments for the same reason.

glfw only reports what is held when asked, so a button pressed and released between two reads is invisible; what
this module can do is not lose a press seen at a read no step used (:meth:`GamepadSlots.keep`, :func:`latch_state`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from fightdemo import resources
from fightdemo.input.command import STICK_DEADZONE, TRIGGER_THRESHOLD, Command, apply_deadzone, clamp01

# glfw's GLFW_GAMEPAD_* indices (stable since glfw 3.3; tests check them against the glfw module)
BUTTON_A, BUTTON_B, BUTTON_X, BUTTON_Y = 0, 1, 2, 3
BUTTON_LEFT_BUMPER, BUTTON_RIGHT_BUMPER, BUTTON_BACK, BUTTON_START, BUTTON_GUIDE = 4, 5, 6, 7, 8
BUTTON_LEFT_THUMB, BUTTON_RIGHT_THUMB = 9, 10
BUTTON_DPAD_UP, BUTTON_DPAD_RIGHT, BUTTON_DPAD_DOWN, BUTTON_DPAD_LEFT = 11, 12, 13, 14
AXIS_LEFT_X, AXIS_LEFT_Y, AXIS_RIGHT_X, AXIS_RIGHT_Y, AXIS_LEFT_TRIGGER, AXIS_RIGHT_TRIGGER = 0, 1, 2, 3, 4, 5
MAX_JOYSTICKS = 16  # GLFW_JOYSTICK_1 .. GLFW_JOYSTICK_16

MAPPINGS_PATH = resources.data_dir("assets") / "gamepads" / "gamecontrollerdb.txt"  # the shipped mappings


class GamepadStateLike(Protocol):
    buttons: Sequence[int]
    axes: Sequence[float]


@dataclass(frozen=True)
class GamepadState:
    """A stand-in for glfw's gamepad state: all released, sticks centred, triggers at rest (-1)."""

    buttons: tuple[int, ...] = (0,) * 15
    axes: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, -1.0, -1.0)


def trigger_value(axis: float) -> float:
    """glfw trigger axis (-1 released .. 1 full) -> [0, 1]."""
    return clamp01((axis + 1.0) * 0.5)


def latch_state(earlier: GamepadStateLike, later: GamepadStateLike) -> GamepadState:
    """``later`` with the buttons and triggers down in ``earlier`` still down (the sticks are ``later``'s): a press
    seen at a read no step used still reaches the next step."""
    buttons = tuple(max(a, b) for a, b in zip(earlier.buttons, later.buttons, strict=True))
    axes = list(later.axes)
    for i in (AXIS_LEFT_TRIGGER, AXIS_RIGHT_TRIGGER):
        axes[i] = max(earlier.axes[i], later.axes[i])
    return GamepadState(buttons, tuple(axes))


def gamepad_to_command(
    state: GamepadStateLike, deadzone: float = STICK_DEADZONE, trigger_threshold: float = TRIGGER_THRESHOLD
) -> Command:
    """Game mapping of a glfw gamepad state; glfw's left/right y (down positive) is flipped to forward positive."""
    b, a = state.buttons, state.axes
    tl, tr = trigger_value(a[AXIS_LEFT_TRIGGER]), trigger_value(a[AXIS_RIGHT_TRIGGER])
    return Command(
        move=apply_deadzone(a[AXIS_LEFT_X], -a[AXIS_LEFT_Y], deadzone),
        sprint=bool(b[BUTTON_LEFT_THUMB]),
        aim=apply_deadzone(a[AXIS_RIGHT_X], -a[AXIS_RIGHT_Y], deadzone),
        punch=bool(b[BUTTON_A]),
        kick=bool(b[BUTTON_X]),
        signature=bool(b[BUTTON_B]),
        avoid=bool(b[BUTTON_Y]),
        advanced_l=tl > trigger_threshold,
        advanced_r=tr > trigger_threshold,
        trigger_l=tl,
        trigger_r=tr,
        pause=bool(b[BUTTON_START]),
    )


class GamepadSlots:
    """Up to two glfw gamepads assigned to fighters 1 and 2, first come first served, once per :meth:`poll`.

    A fighter keeps its pad while it stays plugged in, whatever the other pad does. When its pad goes
    (not present, or no longer a mapped gamepad) the fighter reads ``Command.idle(connected=False)`` -
    the game freezes that fighter and carries on - until a free gamepad appears, which then fills the
    empty slot. Needs ``glfw.init()`` when the glfw defaults are used. A caller that polls more often than it steps
    (once a display frame) calls :meth:`keep` after a poll no step used, so that poll's presses reach the next step.
    """

    def __init__(
        self,
        joystick_present: Callable[[int], Any] | None = None,
        joystick_is_gamepad: Callable[[int], Any] | None = None,
        get_gamepad_state: Callable[[int], GamepadStateLike | None] | None = None,
        *,
        fighters: tuple[int, ...] = (1, 2),
        max_joysticks: int = MAX_JOYSTICKS,
        deadzone: float = STICK_DEADZONE,
        trigger_threshold: float = TRIGGER_THRESHOLD,
    ) -> None:
        if joystick_present is None or joystick_is_gamepad is None or get_gamepad_state is None:
            import glfw

            joystick_present = joystick_present or glfw.joystick_present
            joystick_is_gamepad = joystick_is_gamepad or glfw.joystick_is_gamepad
            get_gamepad_state = get_gamepad_state or glfw.get_gamepad_state
        self._present, self._is_gamepad, self._get_state = joystick_present, joystick_is_gamepad, get_gamepad_state
        self.fighters, self.max_joysticks = fighters, max_joysticks
        self.deadzone, self.trigger_threshold = deadzone, trigger_threshold
        self._jid: dict[int, int | None] = dict.fromkeys(fighters)
        self._cmd: dict[int, Command] = {f: Command.idle(connected=False) for f in fighters}
        self._read: dict[int, tuple[int, GamepadStateLike]] = {}  # fighter -> (pad, state) of the last poll
        self._kept: dict[int, tuple[int, GamepadStateLike]] = {}  # ... that no step used (see keep)

    def _usable(self, jid: int) -> bool:
        return bool(self._present(jid)) and bool(self._is_gamepad(jid))

    def poll(self) -> None:
        """Drop vanished pads, hand free gamepads to empty slots (lowest fighter first), read every slot."""
        for f, jid in self._jid.items():
            if jid is not None and not self._usable(jid):
                self._jid[f] = None
        taken = {jid for jid in self._jid.values() if jid is not None}
        for jid in range(self.max_joysticks):
            free = next((f for f in self.fighters if self._jid[f] is None), None)
            if free is None:
                break
            if jid not in taken and self._usable(jid):
                self._jid[free] = jid
                taken.add(jid)
        kept, self._kept, self._read = self._kept, {}, {}
        for f, jid in self._jid.items():
            state = self._get_state(jid) if jid is not None else None
            if state is None:
                self._cmd[f] = Command.idle(connected=False)
                continue
            if f in kept and kept[f][0] == jid:
                state = latch_state(kept[f][1], state)
            self._read[f] = (jid, state)
            self._cmd[f] = gamepad_to_command(state, self.deadzone, self.trigger_threshold)

    def keep(self) -> None:
        """No step used the last poll: its buttons and triggers stay down in the next poll's commands."""
        self._kept = dict(self._read)

    def command(self, fighter: int) -> Command:
        return self._cmd[fighter]

    def assignment(self) -> dict[int, int | None]:
        """Fighter -> glfw joystick id (None while the fighter has no pad)."""
        return dict(self._jid)


# --- SDL_GameControllerDB --------------------------------------------------------------------------

_GUID = re.compile(r"[0-9a-fA-F]{32}")
_CONTROL = re.compile(r"[+-]?[a-z][a-z0-9]*")
_INPUT = re.compile(r"[+-]?(?:a\d+~?|b\d+|h\d+\.\d+)?")  # axis (half/inverted), button, hat.mask, or unbound
_FREE_TEXT = ("platform", "hint", "crc", "sdk>=", "sdk<=", "face")


def parse_mapping(line: str) -> tuple[str, str, dict[str, str]]:
    """Split one SDL mapping line into (guid, name, {control: binding}); ValueError if it is not one."""
    parts = line.strip().rstrip(",").split(",")
    if len(parts) < 3 or not _GUID.fullmatch(parts[0]) or not parts[1]:
        raise ValueError(f"not an SDL gamepad mapping (guid,name,control:binding,...): {line[:80]!r}")
    bindings = {}
    for p in parts[2:]:
        control, sep, value = p.partition(":")
        free = control in _FREE_TEXT
        if not sep or not (free or (_CONTROL.fullmatch(control) and _INPUT.fullmatch(value))):
            raise ValueError(f"bad binding {p!r} in mapping for {parts[1]!r}")
        bindings[control] = value
    return parts[0].lower(), parts[1], bindings


def mapping_lines(text: str) -> list[str]:
    """The mapping lines of a gamecontrollerdb.txt text (blank lines and ``#`` comments dropped)."""
    return [s for s in (line.strip() for line in text.splitlines()) if s and not s.startswith("#")]


def load_mappings(path: str | Path | None = None, update: Callable[[str], Any] | None = None) -> int:
    """Pass the mapping file (default: the user folder's gamecontrollerdb.txt, else the shipped one) to
    ``glfw.update_gamepad_mappings``; returns how many mapping lines it passed.

    A missing file passes nothing and returns 0 (glfw's built-in mappings stay). glfw itself skips
    lines for other platforms and replaces mappings with the same GUID. Call after ``glfw.init()``.
    """
    path = Path(path) if path else resources.gamepad_mappings()
    if not path.is_file():
        return 0
    text = path.read_text(encoding="utf-8")
    lines = mapping_lines(text)
    if not lines:
        return 0
    if update is None:
        import glfw

        update = glfw.update_gamepad_mappings
    if not update(text):
        raise RuntimeError(
            f"glfw rejected the gamepad mappings in {path} (is glfw initialised? it needs glfw.init() first)"
        )
    return len(lines)
