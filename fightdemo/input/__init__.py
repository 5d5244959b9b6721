"""Input: turns a device (gamepad, raw Sony HID pad, keyboard) or an input script into per-fighter commands.

Every backend is an :class:`InputSource`: the game calls ``poll()`` once per 30 Hz simulation step,
then ``command(fighter)`` for fighters 1 and 2. A fighter whose device is gone gets
``Command.idle(connected=False)``: the game freezes that fighter's input and carries on.
Attacks launch on press edges: ``pressed(previous, current)``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from fightdemo.input.command import (
    BUTTONS,
    STICK_DEADZONE,
    TRIGGER_THRESHOLD,
    Command,
    Pressed,
    apply_deadzone,
    pressed,
)
from fightdemo.input.gamepad import GamepadSlots, GamepadState, gamepad_to_command, load_mappings
from fightdemo.input.hid import (
    HidInput,
    HidPad,
    HidUnavailable,
    PadInfo,
    PadState,
    ReportError,
    enumerate_pads,
    pad_to_command,
    parse_report,
)
from fightdemo.input.keyboard import CONTROLS, KEYMAPS, KeyboardInput, controls_table, keys_to_command
from fightdemo.input.script import ScriptError, ScriptInput, random_script


@runtime_checkable
class InputSource(Protocol):
    """Anything that yields per-fighter commands: ``poll()`` once per step, then ``command(fighter)``."""

    def poll(self) -> None: ...

    def command(self, fighter: int) -> Command: ...


__all__ = [
    "BUTTONS", "CONTROLS", "KEYMAPS", "STICK_DEADZONE", "TRIGGER_THRESHOLD",
    "Command", "GamepadSlots", "GamepadState", "HidInput", "HidPad", "HidUnavailable", "InputSource", "KeyboardInput",
    "PadInfo", "PadState", "Pressed", "ReportError", "ScriptError", "ScriptInput",
    "apply_deadzone", "controls_table", "enumerate_pads", "gamepad_to_command", "keys_to_command", "load_mappings",
    "pad_to_command", "parse_report", "pressed", "random_script",
]  # fmt: skip
