import math

import pytest

from fightdemo.input import BUTTONS, Command, InputSource, Pressed, apply_deadzone, pressed


def test_idle_is_neutral_and_marks_disconnect():
    c = Command.idle()
    assert c.move == (0.0, 0.0) and c.aim == (0.0, 0.0) and c.buttons() == frozenset() and c.connected
    assert Command.idle(connected=False) == Command(connected=False)


@pytest.mark.parametrize(
    "kwargs", [{"move": (1.5, 0.0)}, {"aim": (0.0, -1.01)}, {"move": (0.0,)}, {"trigger_l": 1.2}, {"trigger_r": -0.1}]
)
def test_out_of_range_values_are_rejected(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Command(**kwargs)


def test_press_edges_fire_once_per_press():
    idle, punch, punch_kick = Command(), Command(punch=True), Command(punch=True, kick=True)
    assert pressed(None, punch).names() == {"punch"}
    assert pressed(idle, punch) == Pressed(punch=True)
    assert not pressed(punch, punch).any()  # held: no new launch
    assert pressed(punch, punch_kick).names() == {"kick"}
    assert not pressed(punch_kick, idle).any()  # releases are not presses
    assert pressed(idle, punch).punch  # released and pressed again fires again


def test_press_edges_around_disconnects():
    held = Command(avoid=True, sprint=True)
    assert not pressed(held, Command(avoid=True, connected=False)).any()  # frozen input launches nothing
    assert pressed(Command(connected=False), held).names() == {"avoid", "sprint"}  # came back with it held


def test_every_button_has_an_edge_flag():
    for b in BUTTONS:
        assert pressed(Command(), Command(**{b: True})).names() == {b}


def test_deadzone_ramps_from_zero_and_clamps_to_unit_disc():
    assert apply_deadzone(0.1, -0.05) == (0.0, 0.0)
    assert apply_deadzone(0.0, 0.0) == (0.0, 0.0)
    x, y = apply_deadzone(0.0, 0.2, deadzone=0.15)
    assert x == 0.0 and 0.0 < y < 0.1  # no jump at the deadzone edge
    assert apply_deadzone(1.0, 0.0) == (1.0, 0.0)
    cx, cy = apply_deadzone(1.0, 1.0)  # square-gate corner
    assert math.isclose(math.hypot(cx, cy), 1.0) and math.isclose(cx, cy)
    assert all(-1.0 <= v <= 1.0 for v in apply_deadzone(-1.0, -1.0))


def test_input_source_protocol_is_structural():
    class Fake:
        def poll(self):
            pass

        def command(self, fighter):
            return Command()

    assert isinstance(Fake(), InputSource) and not isinstance(object(), InputSource)
