"""The game's flow: title screen (players, AI difficulty), fight, pause menu, results; by keyboard and gamepad.

Pure: :func:`menu_input` turns the held keys and gamepad buttons into menu actions, :func:`pressed_actions` keeps
their press edges, and :func:`flow_step` moves between screens and says what the game must do (start, restart,
resume, title, quit). The window draws the current menu with the player HUD (:func:`menu_of`).

Keys: arrows or W/S/A/D move, Enter, Space or J confirm, Backspace goes back, Esc or Numpad Enter (the players' pause
keys) pause and resume. Gamepad (glfw layout): d-pad moves, A confirms, B goes back, Start pauses and resumes.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, fields, replace

from fightdemo.game.ai import LEVELS
from fightdemo.input.keyboard import KEYS

MENU_KEYS = {
    "up": ("UP", "W"),
    "down": ("DOWN", "S"),
    "left": ("LEFT", "A"),
    "right": ("RIGHT", "D"),
    "confirm": ("ENTER", "SPACE", "J"),
    "back": ("BACKSPACE",),
    "pause": ("ESCAPE", "KP_ENTER"),
}
EXTRA_KEYS = {"ENTER": 257, "SPACE": 32, "BACKSPACE": 259}  # glfw codes the players' key maps do not use
PAD_BUTTONS = {"up": (11,), "down": (13,), "left": (14,), "right": (12,), "confirm": (0,), "back": (1,), "pause": (7,)}
DIFFICULTIES = tuple(LEVELS)


def key_code(name: str) -> int:
    return EXTRA_KEYS[name] if name in EXTRA_KEYS else KEYS[name]


MENU_CODES = frozenset(key_code(k) for keys in MENU_KEYS.values() for k in keys)  # the keys the window polls
TITLE_FIGHT = 2  # the title menu's FIGHT item (see menu_of)


@dataclass(frozen=True)
class MenuInput:
    up: bool = False
    down: bool = False
    left: bool = False
    right: bool = False
    confirm: bool = False
    back: bool = False
    pause: bool = False


def menu_input(keys_down: Collection[int], pad_buttons: Collection[int] = ()) -> MenuInput:
    """The menu actions held: any of their keys (glfw codes) or gamepad buttons (glfw gamepad indices) down."""
    return MenuInput(
        **{
            a: any(key_code(k) in keys_down for k in MENU_KEYS[a]) or any(b in pad_buttons for b in PAD_BUTTONS[a])
            for a in MENU_KEYS
        }
    )


def pressed_actions(previous: MenuInput, current: MenuInput) -> MenuInput:
    """The actions whose key or button went down since ``previous``."""
    return MenuInput(**{f.name: getattr(current, f.name) and not getattr(previous, f.name) for f in fields(MenuInput)})


def opening_item(screen: str) -> int:
    """The item a menu opens on: FIGHT on the title (Enter starts a match at once), else the first."""
    return TITLE_FIGHT if screen == "title" else 0


@dataclass(frozen=True)
class Flow:
    screen: str = "title"  # title, fight, paused, results
    selected: int = -1  # the highlighted item; left out (-1): the screen's opening item
    players: int = 1
    difficulty: str = "normal"

    def __post_init__(self) -> None:
        if self.selected < 0:
            object.__setattr__(self, "selected", opening_item(self.screen))


def menu_of(flow: Flow) -> tuple[str, tuple[str, ...]]:
    """The menu's title and items on this screen (none while fighting)."""
    if flow.screen == "title":
        return "FIGHTDEMO", (f"PLAYERS: {flow.players}", f"CPU: {flow.difficulty.upper()}", "FIGHT", "QUIT")
    if flow.screen == "paused":
        return "PAUSED", ("RESUME", "RESTART", "TITLE", "QUIT")
    if flow.screen == "results":
        return "", ("REMATCH", "TITLE", "QUIT")
    return "", ()


def flow_step(flow: Flow, pressed: MenuInput, match_over: bool = False) -> tuple[Flow, str | None]:
    """The next screen and the game's action this frame: "start" (a new match with the title's choices), "restart",
    "resume", "title", "quit" or None."""
    if flow.screen == "fight":
        if pressed.pause:
            return replace(flow, screen="paused", selected=0), None
        if match_over:
            return replace(flow, screen="results", selected=0), None
        return flow, None
    if flow.screen == "paused" and (pressed.pause or pressed.back):
        return replace(flow, screen="fight"), "resume"
    _, items = menu_of(flow)
    sel = flow.selected
    if pressed.up or pressed.down:
        sel = (sel + (1 if pressed.down else -1)) % len(items)
        return replace(flow, selected=sel), None
    item = items[sel]
    step = 1 if pressed.right or pressed.confirm else -1 if pressed.left else 0
    if item.startswith("PLAYERS") and step:
        return replace(flow, players=2 if flow.players == 1 else 1), None
    if item.startswith("CPU") and step:
        i = DIFFICULTIES.index(flow.difficulty)
        return replace(flow, difficulty=DIFFICULTIES[(i + step) % len(DIFFICULTIES)]), None
    if not pressed.confirm:
        return flow, None
    action = {"FIGHT": "start", "RESUME": "resume", "RESTART": "restart", "REMATCH": "restart"}.get(item)
    if action:
        return replace(flow, screen="fight", selected=0), action
    if item == "TITLE":
        return replace(flow, screen="title", selected=opening_item("title")), "title"
    return flow, "quit" if item == "QUIT" else None
