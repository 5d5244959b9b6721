import math

import pytest

from fightdemo.input import CONTROLS, KEYMAPS, Command, KeyboardInput, controls_table, keys_to_command, pressed
from fightdemo.input.keyboard import KEYS, PLAYER1, PLAYER2, KeyLatch, install_key_callback

K = KEYS


def cmd(player, *names):
    return keys_to_command({K[n] for n in names}, KEYMAPS[player])


def test_key_codes_match_glfw():
    glfw = pytest.importorskip("glfw")
    for name, code in KEYS.items():
        assert getattr(glfw, f"KEY_{name}") == code, name


def test_nothing_held_is_idle_for_both():
    assert keys_to_command(set(), PLAYER1) == keys_to_command(set(), PLAYER2) == Command.idle()


@pytest.mark.parametrize(
    ("player", "keys", "move"),
    [(1, ("W",), (0.0, 1.0)), (1, ("A",), (-1.0, 0.0)), (1, ("S", "D"), (math.sqrt(0.5), -math.sqrt(0.5))),
     (1, ("W", "S"), (0.0, 0.0)),
     (2, ("UP",), (0.0, 1.0)), (2, ("LEFT", "UP"), (-math.sqrt(0.5), math.sqrt(0.5))), (2, ("RIGHT", "LEFT"),
      (0.0, 0.0))],
)  # fmt: skip
def test_movement(player, keys, move):
    got = cmd(player, *keys).move
    assert all(math.isclose(a, b, abs_tol=1e-12) for a, b in zip(got, move, strict=True))


@pytest.mark.parametrize(
    ("p1", "p2", "action"),
    [("J", "KP_4", "punch"), ("K", "KP_5", "kick"), ("L", "KP_6", "signature"), ("I", "KP_8", "avoid"),
     ("U", "KP_7", "advanced_l"), ("O", "KP_9", "advanced_r"), ("LEFT_SHIFT", "RIGHT_SHIFT", "sprint"),
      ("ESCAPE", "KP_ENTER", "pause")],
)  # fmt: skip
def test_buttons_for_both_players(p1, p2, action):
    assert cmd(1, p1).buttons() == {action} and cmd(2, p2).buttons() == {action}
    assert cmd(2, p1) == Command.idle() and cmd(1, p2) == Command.idle()  # each player's keys only affect that player


def test_advanced_keys_read_as_full_triggers():
    c = cmd(1, "U", "O")
    assert (c.trigger_l, c.trigger_r) == (1.0, 1.0) and c.advanced_l and c.advanced_r


def test_offset_keys():
    assert (
        cmd(1, "T").aim == (0.0, 1.0)
        and cmd(1, "F").aim == (-1.0, 0.0)
        and cmd(1, "G").aim == (0.0, -1.0)
        and cmd(1, "H").aim == (1.0, 0.0)
    )
    assert cmd(2, "HOME").aim == (0.0, 1.0) and cmd(2, "DELETE").aim == (-1.0, 0.0)
    assert cmd(2, "END").aim == (0.0, -1.0) and cmd(2, "PAGE_DOWN").aim == (1.0, 0.0)


def test_both_players_at_once():
    held = {K["W"], K["J"], K["LEFT_SHIFT"], K["DOWN"], K["KP_6"]}
    assert keys_to_command(held, PLAYER1) == Command(move=(0.0, 1.0), punch=True, sprint=True)
    assert keys_to_command(held, PLAYER2) == Command(move=(0.0, -1.0), signature=True)


def test_keymaps_have_no_duplicate_or_shared_keys():
    for m in (PLAYER1, PLAYER2):
        assert len(m.codes()) == len(vars(m))
    assert not PLAYER1.codes() & PLAYER2.codes()


def test_keyboard_input_queries_only_the_mapped_keys():
    asked = []
    held = {K["D"], K["KP_8"]}

    def get_key(window, key):
        assert window == "win"
        asked.append(key)
        return 1 if key in held else 0

    kb = KeyboardInput("win", get_key=get_key)
    kb.poll()
    assert kb.command(1) == Command(move=(1.0, 0.0)) and kb.command(2) == Command(avoid=True)
    assert set(asked) == PLAYER1.codes() | PLAYER2.codes()


def test_controls_table():
    assert len(CONTROLS) == 10 and all(len(row) == 3 for row in CONTROLS)
    table = controls_table()
    assert "| punch (A) | J | Numpad 4 |" in table and "| move (left stick) | W A S D | arrow keys |" in table
    assert "| offset (right stick) | T F G H | Home Delete End Page Down |" in table


class FakeKeys:
    """A keyboard for :class:`KeyboardInput`: ``down`` is what glfw.get_key reports, ``tap`` a press and release
    between two polls (key events only)."""

    def __init__(self):
        self.down: set[int] = set()
        self.kb = KeyboardInput("win", get_key=lambda window, key: int(key in self.down))

    def tap(self, name):
        self.kb.key(K[name], 1)  # GLFW_PRESS
        self.kb.key(K[name], 0)  # GLFW_RELEASE


def test_a_tap_between_two_polls_reaches_the_next_poll_exactly_once():
    keys = FakeKeys()
    keys.kb.poll()
    keys.tap("J")
    keys.kb.poll()
    first = keys.kb.command(1)
    keys.kb.poll()
    second = keys.kb.command(1)
    assert first == Command(punch=True) and second == Command.idle()
    assert pressed(Command.idle(), first).names() == {"punch"} and not pressed(first, second).any()
    assert keys.kb.command(2) == Command.idle()


def test_a_tap_a_step_did_not_use_is_kept_for_the_next_poll():
    """The window polls every display frame and steps at 30 Hz: a frame without a step keeps its presses."""
    keys = FakeKeys()
    keys.tap("K")
    keys.kb.poll()  # a display frame that ran no step
    keys.kb.keep()
    keys.kb.poll()  # the next step's frame
    assert keys.kb.command(1) == Command(kick=True)
    keys.kb.poll()
    assert keys.kb.command(1) == Command.idle()


def test_held_keys_and_repeats_are_not_latched_again():
    keys = FakeKeys()
    keys.down.add(K["W"])
    keys.kb.key(K["W"], 1)
    keys.kb.key(K["W"], 2)  # GLFW_REPEAT
    keys.kb.poll()
    assert keys.kb.command(1) == Command(move=(0.0, 1.0))
    keys.down.clear()
    keys.kb.poll()
    assert keys.kb.command(1) == Command.idle()


def test_key_latch_codes_and_the_chained_callback():
    latch = KeyLatch({K["J"]})
    latch.key(K["J"], 1)
    latch.key(K["Q"], 1)  # not watched
    assert latch.take() == {K["J"]} and latch.take() == frozenset()

    class FakeGlfw:
        def __init__(self):
            self.cb = lambda *a: seen.append(("imgui", a[1]))  # a callback someone set before

        def set_key_callback(self, window, cb):
            previous, self.cb = self.cb, cb
            return previous

    seen = []
    g = FakeGlfw()
    install_key_callback("win", lambda key, action: seen.append(("latch", key)), glfw=g)
    g.cb("win", K["J"], 0, 1, 0)
    assert seen == [("latch", K["J"]), ("imgui", K["J"])]
