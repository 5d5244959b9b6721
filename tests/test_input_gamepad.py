import subprocess
import sys

import pytest

from fightdemo.input import Command, GamepadSlots, GamepadState, gamepad_to_command, load_mappings
from fightdemo.input import gamepad as gp
from fightdemo.input.gamepad import MAPPINGS_PATH, mapping_lines, parse_mapping


def state(buttons=(), lx=0.0, ly=0.0, rx=0.0, ry=0.0, lt=-1.0, rt=-1.0):
    b = [0] * 15
    for i in buttons:
        b[i] = 1
    return GamepadState(tuple(b), (lx, ly, rx, ry, lt, rt))


def test_indices_match_glfw():
    glfw = pytest.importorskip("glfw")
    for name in ["A", "B", "X", "Y", "LEFT_BUMPER", "RIGHT_BUMPER", "BACK", "START", "GUIDE", "LEFT_THUMB",
     "RIGHT_THUMB",
                 "DPAD_UP", "DPAD_RIGHT", "DPAD_DOWN", "DPAD_LEFT"]:  # fmt: skip
        assert getattr(gp, f"BUTTON_{name}") == getattr(glfw, f"GAMEPAD_BUTTON_{name}")
    for name in ["LEFT_X", "LEFT_Y", "RIGHT_X", "RIGHT_Y", "LEFT_TRIGGER", "RIGHT_TRIGGER"]:
        assert getattr(gp, f"AXIS_{name}") == getattr(glfw, f"GAMEPAD_AXIS_{name}")
    assert gp.MAX_JOYSTICKS == glfw.JOYSTICK_LAST + 1


def test_neutral_state_is_idle():
    assert gamepad_to_command(GamepadState()) == Command.idle()


def test_y_axes_are_flipped_to_forward_positive():
    c = gamepad_to_command(state(ly=-1.0, ry=1.0))  # glfw: stick pushed up reads -1
    assert c.move == (0.0, 1.0) and c.aim == (0.0, -1.0)
    assert gamepad_to_command(state(lx=1.0)).move == (1.0, 0.0)


def test_deadzone():
    assert gamepad_to_command(state(lx=0.1, ly=-0.1, rx=-0.12)).move == (0.0, 0.0)
    assert gamepad_to_command(state(lx=0.1, ly=-0.1, rx=-0.12)).aim == (0.0, 0.0)
    x, _ = gamepad_to_command(state(lx=0.3)).move
    assert 0.0 < x < 0.3
    assert gamepad_to_command(state(lx=0.3), deadzone=0.0).move == (0.3, 0.0)


def test_trigger_threshold():
    c = gamepad_to_command(state())
    assert (c.trigger_l, c.trigger_r, c.advanced_l, c.advanced_r) == (0.0, 0.0, False, False)
    half = gamepad_to_command(state(lt=0.0, rt=0.2))  # 0.5 is not past the threshold, 0.6 is
    assert half.trigger_l == 0.5 and not half.advanced_l and half.advanced_r
    full = gamepad_to_command(state(lt=1.0), trigger_threshold=0.9)
    assert full.trigger_l == 1.0 and full.advanced_l


@pytest.mark.parametrize(
    ("button", "action"),
    [(gp.BUTTON_A, "punch"), (gp.BUTTON_X, "kick"), (gp.BUTTON_B, "signature"), (gp.BUTTON_Y, "avoid"),
     (gp.BUTTON_LEFT_THUMB, "sprint"), (gp.BUTTON_START, "pause"), (gp.BUTTON_DPAD_UP, None),
      (gp.BUTTON_LEFT_BUMPER, None)],
)  # fmt: skip
def test_buttons(button, action):
    assert gamepad_to_command(state([button])).buttons() == ({action} if action else set())


class FakeGlfw:
    """Joysticks by id: present ones map to a state (None = present but no gamepad mapping)."""

    def __init__(self):
        self.pads: dict[int, GamepadState | None] = {}

    def present(self, jid):
        return int(jid in self.pads)

    def is_gamepad(self, jid):
        return self.pads.get(jid) is not None

    def get_state(self, jid):
        return self.pads.get(jid)

    def slots(self):
        return GamepadSlots(self.present, self.is_gamepad, self.get_state)


def test_no_pads_means_disconnected_fighters():
    s = FakeGlfw().slots()
    s.poll()
    assert s.command(1) == s.command(2) == Command.idle(connected=False)
    assert s.assignment() == {1: None, 2: None}


def test_hot_unplug_and_replug():
    g = FakeGlfw()
    g.pads = {0: state([gp.BUTTON_A]), 1: state(lx=1.0)}
    s = g.slots()
    s.poll()
    assert s.assignment() == {1: 0, 2: 1}
    assert s.command(1).punch and s.command(2).move == (1.0, 0.0)

    del g.pads[1]  # pad 2 unplugged mid-fight
    g.pads[0] = state([gp.BUTTON_X])
    s.poll()
    assert s.command(2) == Command.idle(connected=False)  # frozen, neutral
    assert s.command(1) == Command(kick=True)  # fighter 1 unaffected, still live
    assert s.assignment() == {1: 0, 2: None}

    g.pads[1] = state(ly=-1.0)  # back again
    s.poll()
    assert s.assignment() == {1: 0, 2: 1}
    assert s.command(2).connected and s.command(2).move == (0.0, 1.0)


def test_assignment_is_stable_when_the_other_pad_leaves():
    g = FakeGlfw()
    g.pads = {0: state(), 1: state([gp.BUTTON_Y])}
    s = g.slots()
    s.poll()
    del g.pads[0]  # fighter 1's pad leaves; fighter 2 keeps its pad
    s.poll()
    assert s.assignment() == {1: None, 2: 1} and s.command(2).avoid and not s.command(1).connected
    g.pads[3] = state([gp.BUTTON_B])  # a new pad (another id) fills the empty slot
    s.poll()
    assert s.assignment() == {1: 3, 2: 1} and s.command(1).signature


def test_first_come_first_served_and_unmapped_joysticks_ignored():
    g = FakeGlfw()
    g.pads = {2: None, 5: state()}  # joystick 2 has no gamepad mapping
    s = g.slots()
    s.poll()
    assert s.assignment() == {1: 5, 2: None}
    g.pads[1] = state()
    g.pads[7] = state()
    s.poll()
    assert s.assignment() == {1: 5, 2: 1}  # the lowest free id takes the free slot, nobody moves


def test_state_vanishing_between_checks_reads_disconnected():
    g = FakeGlfw()
    g.pads = {0: state()}
    s = GamepadSlots(g.present, g.is_gamepad, lambda jid: None)
    s.poll()
    assert s.assignment()[1] == 0 and not s.command(1).connected


def test_a_press_no_step_used_is_kept_for_the_next_poll():
    """The window polls every display frame: a button seen at a frame without a step reaches the next step."""
    g = FakeGlfw()
    g.pads = {0: state([gp.BUTTON_A], lt=1.0)}
    s = g.slots()
    s.poll()  # a display frame that ran no step
    s.keep()
    g.pads[0] = state(lx=1.0)  # released (trigger too) before the next step's frame
    s.poll()
    assert s.command(1) == Command(move=(1.0, 0.0), punch=True, advanced_l=True, trigger_l=1.0)
    s.poll()  # the step used it: gone
    assert s.command(1) == Command(move=(1.0, 0.0))
    s.keep()
    g.pads = {1: state([gp.BUTTON_X])}  # another pad in the slot: nothing of the old one carries over
    g.pads[0] = None
    s.poll()
    assert s.assignment()[1] == 1 and s.command(1) == Command(kick=True)


# --- SDL mapping database ------------------------------------------------------------------------


def test_missing_mapping_file_passes_nothing(tmp_path):
    calls = []
    assert load_mappings(tmp_path / "none.txt", update=calls.append) == 0 and calls == []


def test_load_mappings_passes_the_text_and_counts_lines(tmp_path):
    p = tmp_path / "db.txt"
    p.write_text("# comment\n\n" + replace_line("x") + "\n" + replace_line("y") + "\n", encoding="utf-8")
    got = []
    assert load_mappings(p, update=lambda text: got.append(text) or True) == 2
    assert got == [p.read_text(encoding="utf-8")]
    with pytest.raises(RuntimeError, match="glfw.init"):
        load_mappings(p, update=lambda text: False)


def replace_line(name):
    return (
        f"030000004c050000c405000000000000,{name},a:b1,b:b2,leftx:a0,lefty:a1,lefttrigger:a3,"
        "dpup:h0.1,-rightx:-a2,platform:Windows,"
    )


def test_parse_mapping():
    guid, name, b = parse_mapping(replace_line("PS4 Controller"))
    assert guid == "030000004c050000c405000000000000" and name == "PS4 Controller"
    assert b["a"] == "b1" and b["dpup"] == "h0.1" and b["-rightx"] == "-a2" and b["platform"] == "Windows"
    for bad in [
        "hello",
        "0300,PS4,a:b1",
        "030000004c050000c405000000000000,,a:b1",
        "030000004c050000c405000000000000,X,a:q1",
    ]:
        with pytest.raises(ValueError):
            parse_mapping(bad)


def test_shipped_mapping_file_is_valid_and_covers_sony_pads():
    lines = mapping_lines(MAPPINGS_PATH.read_text(encoding="utf-8"))
    parsed = [parse_mapping(line) for line in lines]
    keys = [(guid, b["platform"]) for guid, _, b in parsed]
    assert len(keys) == len(set(keys))
    guids = " ".join(guid for guid, _ in keys)
    for product in ("c405", "cc09", "e60c"):  # DS4 v1, v2, DualSense (little-endian in the GUID)
        assert f"4c050000{product}" in guids
    assert {"Windows", "Linux"} <= {p for _, p in keys}
    for _, _, b in parsed:
        assert {"a", "b", "x", "y", "leftx", "lefty", "lefttrigger", "righttrigger", "start"} <= set(b)


def test_shipped_mapping_file_loads_into_real_glfw():
    pytest.importorskip("glfw")
    # in a child process: glfw is global state, keep it out of this test session
    code = (
        "import glfw\nfrom fightdemo.input.gamepad import load_mappings\n"
        "glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_NULL)\nassert glfw.init()\n"
        "print(load_mappings())\nglfw.terminate()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    if out.returncode != 0 and "PLATFORM" in out.stderr:
        pytest.skip("glfw without the null platform (needs glfw 3.4)")
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.split()[-1]) == len(mapping_lines(MAPPINGS_PATH.read_text(encoding="utf-8")))
