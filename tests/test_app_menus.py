"""The game's flow driven by scripted keys and gamepad buttons: title (players, CPU difficulty), fight, pause menu,
results; and a window session's commands replayed headless give the same motion."""

import hashlib

import numpy as np
import pytest

from fightdemo.app.menus import Flow, MenuInput, flow_step, key_code, menu_input, menu_of, pressed_actions


def drive(keys_per_frame, flow=None, over_at=(), pads=False):
    """Feed one set of held key names (or gamepad button numbers) per frame; returns the flows and actions."""
    flow, prev, seen = flow or Flow(), MenuInput(), []
    for i, held in enumerate(keys_per_frame):
        now = menu_input((), held) if pads else menu_input({key_code(k) for k in held})
        flow, action = flow_step(flow, pressed_actions(prev, now), i in over_at)
        prev = now
        seen.append((flow, action))
    return seen


def test_title_opens_on_fight():
    title, items = menu_of(Flow())
    assert title == "FIGHTDEMO" and items[Flow().selected] == "FIGHT"
    assert drive([("ENTER",)])[-1][1] == "start"  # Enter at once starts a match
    assert drive([("UP",), (), ("UP",)])[-1][0].selected == 0  # PLAYERS is two items up


def test_title_choices_by_keyboard_then_fight():
    keys = [(), ("UP",), (), ("UP",), (), ("RIGHT",), (), ("DOWN",), (), ("D",), (), ("D",), (), ("S",), (), ("ENTER",)]
    seen = drive(keys + [()])
    flow, action = seen[-2]
    assert action == "start" and flow.screen == "fight" and flow.players == 2 and flow.difficulty == "easy"
    assert [a for _, a in seen if a] == ["start"]
    assert drive([("DOWN",), ("DOWN",)])[-1][0].selected == 3  # held: one step (FIGHT to QUIT), not one per frame


def test_pause_menu_resume_restart_and_quit():
    fight = Flow(screen="fight")
    assert drive([("ESCAPE",), (), ("ESCAPE",)], fight)[-1] == (fight, "resume")
    seen = drive([("KP_ENTER",), (), ("DOWN",), (), ("SPACE",)], fight)
    assert seen[-1][1] == "restart" and seen[-1][0].screen == "fight"
    seen = drive([("ESCAPE",), (), ("UP",), (), ("ENTER",)], fight)
    assert seen[-1][1] == "quit"
    assert menu_of(Flow(screen="paused"))[1][:2] == ("RESUME", "RESTART")


def test_results_after_the_match_rematch_or_title_by_gamepad():
    fight = Flow(screen="fight")
    seen = drive([(), (), (0,), (), (13,), (), (0,)], fight, over_at={1}, pads=True)
    assert seen[1][0].screen == "results" and seen[2][1] == "restart"
    assert seen[-1][1] is None and seen[-1][0].screen == "fight"  # after the rematch: fighting again
    seen = drive([(), (13,), (), (0,)], Flow(screen="results"), pads=True)
    assert seen[-1] == (Flow(screen="title"), "title")
    start = drive([(11,), (), (13,), (), (0,)], Flow(), pads=True)  # d-pad up and down again to FIGHT, A
    assert start[-1][1] == "start"
    assert drive([(13,), (), (0,)], Flow(), pads=True)[-1][1] == "quit"  # d-pad down from FIGHT: QUIT
    assert drive([(7,)], fight, pads=True)[-1][0].screen == "paused"  # Start pauses


@pytest.fixture(scope="module")
def models():
    from fightdemo.game.models import load_models

    return load_models(threads=1)


def test_session_commands_replay_headless_to_the_same_motion(models, tmp_path):
    """What `play --save-replay` writes: the session's commands (the CPU's included) replay to the same poses."""
    from fightdemo.app.session import Session
    from fightdemo.game.rules import rules_from_dict
    from fightdemo.game.runner import run
    from fightdemo.input.command import Command
    from fightdemo.input.replay import write_replay
    from fightdemo.input.script import ScriptInput

    rules = rules_from_dict({"match": {"round_seconds": 3.0, "intro_seconds": 0.3, "rounds": 1, "wins_needed": 1}})
    session = Session.start(models, 2, 0, rules=rules)
    session.set_difficulty("hard", players=1)
    rng = np.random.default_rng(5)
    poses = []
    for i in range(120):
        move = (0.0, 0.7) if i < 40 else (float(rng.uniform(-1, 1)), 0.0)
        session.advance([Command(move=move, punch=i % 17 == 0), Command(ai=True)])
        poses.append([f.character.positions.copy() for f in session.fighters])
    write_replay(tmp_path / "r.toml", session.commands)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p[k]).tobytes() for k in (0, 1) for p in poses))
    again = run(ScriptInput(tmp_path / "r.toml"), models, rules=rules)
    assert again["motion_sha256"] == digest.hexdigest()
