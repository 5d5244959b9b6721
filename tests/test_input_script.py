import copy

import pytest

from fightdemo.input import Command, InputSource, ScriptError, ScriptInput, pressed, random_script
from fightdemo.input.script import ATTACKS, SCRIPTS_DIR


def script(*events, fighter=1, **top):
    return {"name": "t", **top, f"fighter{fighter}": list(events)}


def commands(s, fighter, frames):
    return [s.command(fighter, f) for f in frames]


def test_move_holds_until_changed():
    s = ScriptInput(script({"at": 0.0, "move": [0.0, 1.0]}, {"at": 1.5, "move": [0.5, 0.0]}))
    assert all(c.move == (0.0, 1.0) for c in commands(s, 1, range(45)))
    assert all(c.move == (0.5, 0.0) for c in commands(s, 1, range(45, 200)))
    assert s.command(2, 10) == Command.idle()  # a fighter without events is idle


def test_press_lasts_exactly_one_frame_and_keeps_the_stick():
    s = ScriptInput(script({"frame": 0, "move": [0.0, 0.6]}, {"frame": 45, "press": "punch"}))
    assert [c.punch for c in commands(s, 1, (44, 45, 46))] == [False, True, False]
    assert s.command(1, 45).move == (0.0, 0.6) == s.command(1, 46).move


def test_frame_and_seconds_are_equivalent():
    a = ScriptInput(script({"at": 1.5, "press": "kick"}, {"at": 2.0, "move": [1.0, 0.0]}))
    b = ScriptInput(script({"frame": 45, "press": "kick"}, {"frame": 60, "move": [1.0, 0.0]}))
    assert commands(a, 1, range(100)) == commands(b, 1, range(100))
    c = ScriptInput(script({"at": 1.5, "press": "kick"}, fps=60))
    assert c.command(1, 90).kick and not c.command(1, 45).kick


def test_hold_release_and_release_all():
    s = ScriptInput(
        script(
            {"frame": 10, "hold": ["sprint", "advanced_l"]},
            {"frame": 20, "release": "advanced_l"},
            {"frame": 30, "hold": "kick"},
            {"frame": 40, "release": "all"},
        )
    )
    assert s.command(1, 9) == Command.idle()
    c = s.command(1, 15)
    assert c.sprint and c.advanced_l and c.trigger_l == 1.0
    assert s.command(1, 25).buttons() == {"sprint"}
    assert s.command(1, 35).buttons() == {"sprint", "kick"}
    assert s.command(1, 40) == s.command(1, 99) == Command.idle()


def test_events_on_one_frame_apply_in_order():
    s = ScriptInput(
        script({"frame": 5, "move": [1.0, 0.0], "press": "avoid"}, {"frame": 5, "move": [0.0, -1.0], "press": "kick"})
    )
    c = s.command(1, 5)
    assert c.move == (0.0, -1.0) and c.buttons() == {"avoid", "kick"}
    assert s.command(1, 6).buttons() == frozenset()


def test_ai_flag_and_aim():
    s = ScriptInput(script({"at": 0.0, "ai": True}, {"at": 1.0, "ai": False, "aim": [0.2, -0.4]}, fighter=2))
    assert s.command(2, 0).ai and s.command(2, 29).ai and not s.command(2, 30).ai
    assert s.command(2, 30).aim == (0.2, -0.4) and not s.command(1, 0).ai


def test_duration():
    assert ScriptInput(script({"frame": 59, "move": [0, 1]})).frames == 90  # default: one second past the last event
    assert ScriptInput(script({"frame": 0, "move": [0, 1]}, duration=2.5)).frames == 75


def test_poll_drives_the_input_source_protocol():
    s = ScriptInput(script({"frame": 1, "press": "punch"}, duration=0.1))
    assert isinstance(s, InputSource)
    with pytest.raises(ValueError, match="poll"):
        s.command(1)
    seen = []
    while not s.done():
        s.poll()
        if not s.done():
            seen.append(s.command(1).punch)
    assert seen == [False, True, False]
    with pytest.raises(ValueError, match="fighter"):
        s.command(3, 0)


def test_deterministic():
    d = script({"at": 0.25, "move": [0.3, 0.3]}, {"at": 0.5, "press": "signature"})
    a, b = ScriptInput(copy.deepcopy(d)), ScriptInput(copy.deepcopy(d))
    assert commands(a, 1, range(60)) == commands(b, 1, range(60))


def test_random_script_is_seeded_and_valid():
    assert random_script(30, seed=3) == random_script(30, seed=3) != random_script(30, seed=4)
    ten_minutes = ScriptInput(random_script(600, seed=1))
    assert ten_minutes.frames == 18000
    s = random_script(60, seed=2, ai_fighters=(2,))
    inp = ScriptInput(s)
    assert inp.command(2, 0).ai and not inp.command(1, 0).ai
    for f in (1, 2):
        n_press = sum("press" in e for e in s[f"fighter{f}"])
        prev, edges = None, 0
        for frame in range(inp.frames):
            c = inp.command(f, frame)
            edges += len(pressed(prev, c).names() & set(ATTACKS))
            prev = c
        assert edges == n_press > 20  # every scripted press is its own edge


BAD = [
    ({"fighter1": [{"at": 0, "press": "punchh"}]}, r"fighter1\[0\]: unknown button 'punchh' in 'press'"),
    ({"fighter1": [{"at": 0, "release": ["kick", "jump"]}]}, r"fighter1\[0\]: unknown button 'jump' in 'release'"),
    ({"fighter1": [{"at": 0, "hold": 3}]}, r"'hold' must be a button name"),
    ({"fighter1": [{"at": 0, "move": [0.0, 1.5]}]}, r"fighter1\[0\]: 'move' = \[0.0, 1.5\] is outside \[-1, 1\]"),
    ({"fighter1": [{"at": 0, "aim": [0.5]}]}, r"'aim' must be \[x, y\]"),
    ({"fighter1": [{"at": 0, "move": ["a", 0]}]}, r"'move' must be \[x, y\]"),
    (
        {"fighter2": [{"at": 1.0, "move": [0, 0]}, {"at": 0.5, "move": [0, 1]}]},
        r"fighter2\[1\]: times must not decrease",
    ),
    (
        {"fighter1": [{"frame": 30, "move": [0, 0]}, {"at": 0.5, "move": [0, 1]}]},
        r"fighter1\[1\]: times must not decrease",
    ),
    ({"fighter1": [{"at": 0, "mvoe": [0, 1]}]}, r"fighter1\[0\]: unknown key 'mvoe'"),
    ({"fighter3": []}, r"unknown top-level key 'fighter3'"),
    ({"fighter1": [{"move": [0, 1]}]}, r"fighter1\[0\]: needs exactly one of 'at' \(seconds\) or 'frame'"),
    ({"fighter1": [{"at": 0, "frame": 0, "move": [0, 1]}]}, r"not both"),
    ({"fighter1": [{"at": -1, "move": [0, 1]}]}, r"'at' must be a number of seconds in 0\.\.86400, got -1"),
    ({"fighter1": [{"frame": 1.5, "move": [0, 1]}]}, r"'frame' must be an integer in 0\.\.2592000"),
    ({"fighter1": [{"frame": True, "move": [0, 1]}]}, r"'frame' must be an integer in 0\.\.2592000"),
    ({"fighter1": [{"at": 0}]}, r"fighter1\[0\]: event has no action"),
    ({"fighter1": [{"at": 0, "ai": "yes"}]}, r"'ai' must be true or false"),
    ({"fighter1": [5]}, r"fighter1\[0\]: an event must be a table"),
    ({"fighter1": {"at": 0}}, r"fighter1: must be an array of tables"),
    ({"fps": 0}, r"fps: must be a number in \(0, 1000\]"),
    ({"name": 3}, r"name: must be a string"),
    (
        {"duration": 1.0, "fighter1": [{"at": 2.0, "press": "kick"}]},
        r"duration: 1.0 s \(30 frames\) ends before the last event at frame 60",
    ),
]


@pytest.mark.parametrize(("data", "message"), BAD)
def test_malformed_scripts_name_event_and_field(data, message):
    with pytest.raises(ScriptError, match=message) as e:
        ScriptInput(data, source="bad.toml")
    assert str(e.value).startswith("bad.toml: ")


def test_file_errors_name_the_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text('name = "x"\n[[fighter1]]\nat = 0\npress = "kick"\nmove = [0, 2]\n', encoding="utf-8")
    with pytest.raises(ScriptError, match=rf"{p}: fighter1\[0\]: 'move'"):
        ScriptInput(p)
    p.write_text("name = \n", encoding="utf-8")
    with pytest.raises(ScriptError, match=rf"{p}: not valid TOML"):
        ScriptInput(str(p))
    with pytest.raises(ScriptError, match="missing.toml: cannot read"):
        ScriptInput(tmp_path / "missing.toml")
    with pytest.raises(TypeError):
        ScriptInput(42)


def test_shipped_examples_parse():
    paths = sorted(SCRIPTS_DIR.glob("*.toml"))
    assert {p.stem for p in paths} >= {"showcase", "walk_punch"}
    for p in paths:
        ScriptInput(p)


def test_showcase_is_a_full_exchange_against_the_ai():
    s = ScriptInput(SCRIPTS_DIR / "showcase.toml")
    assert 20 * 30 <= s.frames <= 30 * 30
    cmds = commands(s, 1, range(s.frames))
    used = set().union(*(pressed(a, b).names() for a, b in zip([None, *cmds], cmds, strict=False)))
    assert set(ATTACKS) | {"sprint"} <= used
    assert any(c.move[0] != 0 and c.move[1] == 0 for c in cmds)  # pure strafing
    assert any(c.aim != (0.0, 0.0) for c in cmds)
    assert all(c.ai for c in commands(s, 2, range(s.frames)))


def test_walk_punch_walks_forward_while_punching():
    s = ScriptInput(SCRIPTS_DIR / "walk_punch.toml")
    punches = [c for c in commands(s, 1, range(s.frames)) if c.punch]
    assert len(punches) >= 4 and all(c.move[1] > 0 for c in punches)
