"""Two players on one keyboard: a pure mapping from the set of held glfw key codes to each player's Command.

============================  ==============  ===========================
action (gamepad)              player 1        player 2
============================  ==============  ===========================
move (left stick)             W A S D         arrow keys
sprint (left stick press)     Left Shift      Right Shift
punch (A)                     J               Numpad 4
kick (X)                      K               Numpad 5
signature move (B)            L               Numpad 6
avoid (Y)                     I               Numpad 8
advanced attack (LT)          U               Numpad 7
advanced attack (RT)          O               Numpad 9
offset (right stick)          T F G H         Home Delete End Page Down
pause (Start)                 Esc             Numpad Enter
============================  ==============  ===========================

The attack keys sit in the same shape for both players (J K L / U I O and Numpad 4 5 6 / 7 8 9);
the offset keys are an inverted T (T above F G H; Home above Delete End Page Down). Opposite keys
cancel, diagonals are normalised to unit length, a held trigger key reads as a fully pulled trigger.
Key codes are glfw's ``GLFW_KEY_*`` values (tests check them against the glfw module), so this module
imports without glfw; only :class:`KeyboardInput` queries a window.

Reading which keys are held once a frame misses a key pressed and released between two reads (a quick tap), so
:class:`KeyLatch` also keeps the presses glfw's key callback reports (:func:`install_key_callback`); a key pressed
since the last read counts as held for that read.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, fields
from typing import Any

from fightdemo.input.command import Command

# glfw key codes (glfw3.h)
KEYS = {
    **{chr(c): c for c in range(ord("A"), ord("Z") + 1)},
    **{f"KP_{d}": 320 + d for d in range(10)},
    "ESCAPE": 256, "INSERT": 260, "DELETE": 261, "RIGHT": 262, "LEFT": 263, "DOWN": 264, "UP": 265,
    "PAGE_UP": 266, "PAGE_DOWN": 267, "HOME": 268, "END": 269, "KP_ENTER": 335, "LEFT_SHIFT": 340, "RIGHT_SHIFT": 344,
}  # fmt: skip
_LABELS = {
    "LEFT_SHIFT": "Left Shift",
    "RIGHT_SHIFT": "Right Shift",
    "ESCAPE": "Esc",
    "PAGE_DOWN": "Page Down",
    "KP_ENTER": "Numpad Enter",
}
_PRESS = 1  # GLFW_PRESS


@dataclass(frozen=True)
class KeyMap:
    """One player's keys, by name in :data:`KEYS`."""

    up: str
    down: str
    left: str
    right: str
    sprint: str
    punch: str
    kick: str
    signature: str
    avoid: str
    advanced_l: str
    advanced_r: str
    aim_up: str
    aim_down: str
    aim_left: str
    aim_right: str
    pause: str

    def code(self, action: str) -> int:
        return KEYS[getattr(self, action)]

    def codes(self) -> frozenset[int]:
        return frozenset(KEYS[getattr(self, f.name)] for f in fields(self))


PLAYER1 = KeyMap(
    up="W", down="S", left="A", right="D", sprint="LEFT_SHIFT",
    punch="J", kick="K", signature="L", avoid="I", advanced_l="U", advanced_r="O",
    aim_up="T", aim_down="G", aim_left="F", aim_right="H", pause="ESCAPE",
)  # fmt: skip
PLAYER2 = KeyMap(
    up="UP", down="DOWN", left="LEFT", right="RIGHT", sprint="RIGHT_SHIFT",
    punch="KP_4", kick="KP_5", signature="KP_6", avoid="KP_8", advanced_l="KP_7", advanced_r="KP_9",
    aim_up="HOME", aim_down="END", aim_left="DELETE", aim_right="PAGE_DOWN", pause="KP_ENTER",
)  # fmt: skip
KEYMAPS = {1: PLAYER1, 2: PLAYER2}


def _label(name: str) -> str:
    if name.startswith("KP_") and name[3:].isdigit():
        return f"Numpad {name[3:]}"
    return _LABELS.get(name, name.replace("_", " ").title() if len(name) > 1 else name)


def _keys(m: KeyMap, *actions: str) -> str:
    names = [getattr(m, a) for a in actions]
    return "arrow keys" if names == ["UP", "LEFT", "DOWN", "RIGHT"] else " ".join(_label(n) for n in names)


_ROWS = (
    ("move (left stick)", ("up", "left", "down", "right")),
    ("sprint (left stick press)", ("sprint",)),
    ("punch (A)", ("punch",)),
    ("kick (X)", ("kick",)),
    ("signature move (B)", ("signature",)),
    ("avoid (Y)", ("avoid",)),
    ("advanced attack (LT)", ("advanced_l",)),
    ("advanced attack (RT)", ("advanced_r",)),
    ("offset (right stick)", ("aim_up", "aim_left", "aim_down", "aim_right")),
    ("pause (Start)", ("pause",)),
)
# (action, player 1 keys, player 2 keys), for the README and the in-game help
CONTROLS: tuple[tuple[str, str, str], ...] = tuple(
    (label, _keys(PLAYER1, *acts), _keys(PLAYER2, *acts)) for label, acts in _ROWS
)


def controls_table() -> str:
    """:data:`CONTROLS` as a Markdown table."""
    rows = ["| action | player 1 | player 2 |", "| --- | --- | --- |"]
    rows += [f"| {a} | {p1} | {p2} |" for a, p1, p2 in CONTROLS]
    return "\n".join(rows)


def _axis(held: Collection[int], m: KeyMap, neg: str, pos: str) -> float:
    return float((m.code(pos) in held) - (m.code(neg) in held))


def _unit(x: float, y: float) -> tuple[float, float]:
    n = math.hypot(x, y)
    return (x / n, y / n) if n > 1.0 else (x, y)


class KeyLatch:
    """The keys (glfw codes; all, or only ``codes``) pressed since the last :meth:`take`, fed key events by glfw's
    key callback: a key pressed and released between two reads of the held keys still counts once."""

    def __init__(self, codes: Collection[int] | None = None) -> None:
        self.codes = None if codes is None else frozenset(codes)
        self._pressed: set[int] = set()

    def key(self, key: int, action: int) -> None:
        """One key event (glfw's ``key`` and ``action``): a press is kept; releases and repeats change nothing."""
        if action == _PRESS and (self.codes is None or key in self.codes):
            self._pressed.add(key)

    def take(self) -> frozenset[int]:
        """The keys pressed since the last take (then forgotten)."""
        taken, self._pressed = frozenset(self._pressed), set()
        return taken

    def put_back(self, keys: Collection[int]) -> None:
        """Keep ``keys`` (taken, but not used) for the next :meth:`take`."""
        self._pressed.update(keys)


def install_key_callback(window: Any, on_key: Callable[[int, int], Any], glfw: Any = None) -> None:
    """Set ``window``'s glfw key callback to one that hands every event to ``on_key(key, action)``, then to the
    callback it replaces (imgui's, say), so that neither misses a key. Call it again after anything else sets one."""
    if glfw is None:
        import glfw
    previous: Callable[..., Any] | None = None

    def callback(win: Any, key: int, scancode: int, action: int, mods: int) -> None:
        on_key(key, action)
        if previous is not None:
            previous(win, key, scancode, action, mods)

    previous = glfw.set_key_callback(window, callback)


def keys_to_command(held: Collection[int], keymap: KeyMap) -> Command:
    """The Command of the player using ``keymap`` while the keys ``held`` (glfw key codes) are down."""

    def down(action: str) -> bool:
        return keymap.code(action) in held

    move = _unit(_axis(held, keymap, "left", "right"), _axis(held, keymap, "down", "up"))
    aim = _unit(_axis(held, keymap, "aim_left", "aim_right"), _axis(held, keymap, "aim_down", "aim_up"))
    tl, tr = down("advanced_l"), down("advanced_r")
    return Command(
        move=move, sprint=down("sprint"), aim=aim,
        punch=down("punch"), kick=down("kick"), signature=down("signature"), avoid=down("avoid"),
        advanced_l=tl, advanced_r=tr, trigger_l=float(tl), trigger_r=float(tr), pause=down("pause"),
    )  # fmt: skip


class KeyboardInput:
    """Both players from a glfw window's keyboard; ``get_key`` defaults to ``glfw.get_key`` (injectable for tests).

    Feed it the window's key events (:meth:`key`, from :func:`install_key_callback`): :meth:`poll` then counts a key
    pressed since the previous poll as held, even if it is up again. A caller that polls more often than it steps
    (once a display frame) calls :meth:`keep` after a poll no step used, so its presses reach the next step.
    """

    def __init__(
        self, window: Any, get_key: Callable[[Any, int], int] | None = None, keymaps: dict[int, KeyMap] | None = None
    ) -> None:
        if get_key is None:
            import glfw

            get_key = glfw.get_key
        self.window, self._get_key = window, get_key
        self.keymaps = dict(keymaps or KEYMAPS)
        self._watched = frozenset().union(*(m.codes() for m in self.keymaps.values()))
        self.held: frozenset[int] = frozenset()
        self.latch = KeyLatch(self._watched)
        self.latched: frozenset[int] = frozenset()  # the keys pressed between the previous poll and the last one

    def key(self, key: int, action: int) -> None:
        """One glfw key event (see :class:`KeyLatch`)."""
        self.latch.key(key, action)

    def poll(self) -> None:
        self.latched = self.latch.take()
        self.held = frozenset(k for k in self._watched if self._get_key(self.window, k) == _PRESS) | self.latched

    def keep(self) -> None:
        """No step used the last poll: its presses count again at the next poll."""
        self.latch.put_back(self.latched)

    def command(self, fighter: int) -> Command:
        return keys_to_command(self.held, self.keymaps[fighter])
