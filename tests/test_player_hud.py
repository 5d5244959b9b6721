"""The player HUD in pixels (offscreen EGL): health bars shorter after a hit, banners, round markers; and a recorded
match with its HUD reproducing the headless run's motion bit for bit."""

import numpy as np
import pytest

from fightdemo.app.player_hud import next_lost, player_hud, spark_lines
from fightdemo.game.match import MatchState, _score, new_match
from fightdemo.game.rules import Rules
from fightdemo.render.camera import Camera
from fightdemo.render.hud import HEALTH, LOST, PlayerHud, hud_rects

SIZE = (640, 360)


@pytest.fixture(scope="module")
def ctx():
    from fightdemo.render.offscreen import create_context

    try:
        c = create_context()
    except Exception as e:
        pytest.skip(f"no EGL OpenGL 3.3 context: {e}")
    yield c
    c.release()


def _draw(ctx, hud: PlayerHud) -> np.ndarray:
    from fightdemo.render.hud import HudRenderer
    from fightdemo.render.renderer import Renderer

    r = Renderer(ctx, SIZE)
    r.draw([], Camera())
    HudRenderer(ctx).draw(hud, SIZE, r.output)
    return r.read_pixels()


def _bar_pixels(img: np.ndarray, color: tuple, side: int) -> int:
    """Pixels of ``color`` in the top strip of the screen's left (0) or right (1) half."""
    strip = img[: SIZE[1] // 10, : SIZE[0] // 2] if side == 0 else img[: SIZE[1] // 10, SIZE[0] // 2 :]
    want = np.round(np.array(color[:3]) * 255)
    return int((np.abs(strip.astype(int) - want).max(axis=2) <= 12).sum())


def test_health_bar_shorter_after_a_hit(ctx):
    rules = Rules()
    match = new_match(rules)
    hit = {"type": "hit", "attacker": 1, "defender": 2, "region": "head", "speed": 5.0, "position": [0, 1.6, 1]}
    after, _ = _score(MatchState(**{**match.__dict__, "phase": "fight"}), [hit], rules)
    names = ("PLAYER 1", "CPU 2")
    full = _draw(ctx, player_hud(match, rules, names))
    hurt = _draw(ctx, player_hud(after, rules, names, lost=(1.0, 1.0)))
    for side in (0, 1):
        assert _bar_pixels(full, HEALTH, side) > 2000 and _bar_pixels(full, LOST, side) == 0
    assert _bar_pixels(hurt, HEALTH, 0) == _bar_pixels(full, HEALTH, 0)
    ratio = _bar_pixels(hurt, HEALTH, 1) / _bar_pixels(full, HEALTH, 1)
    assert ratio == pytest.approx(1 - rules.head / rules.health, abs=0.03)  # the bar lost the hit's share
    assert _bar_pixels(hurt, LOST, 1) > 200  # the red stretch shows what the hit took, then drains
    lost = (1.0, 1.0)
    for _ in range(100):
        lost = next_lost(lost, (1.0, after.health[1] / rules.health))
    assert lost[1] == after.health[1] / rules.health


def test_banner_and_round_markers_are_drawn(ctx):
    plain = _draw(ctx, PlayerHud(timer=45))
    won = _draw(ctx, PlayerHud(timer=45, wins=(1, 0), banner="K.O."))
    middle = (slice(SIZE[1] // 4, SIZE[1] // 2), slice(SIZE[0] // 3, 2 * SIZE[0] // 3))
    assert np.abs(won[middle].astype(int) - plain[middle]).max() > 100  # the banner
    assert (np.abs(won.astype(int) - plain).max(axis=2) > 60).sum() > 500
    assert len(hud_rects(PlayerHud(menu=("RESUME", "RESTART", "QUIT"), menu_title="PAUSED"), SIZE)) > 100


def test_sparks_at_the_contact_position():
    rules = Rules()
    s = new_match(rules)
    hit = {"type": "hit", "attacker": 1, "defender": 2, "region": "torso", "speed": 4.0, "position": [0.1, 1.2, 1.9]}
    s, _ = _score(s, [hit], rules)
    lines = spark_lines(s, rules)
    seg, color = lines.segments[0]
    mid = seg.reshape(-1, 3).mean(axis=0)
    assert np.abs(mid - [0.1, 1.2, 1.9]).max() < 0.15 and color[3] == 1.0
    assert spark_lines(new_match(rules), rules) is None


def test_recorded_match_has_the_hud_and_the_runs_motion(tmp_path, ctx):
    from fightdemo.app.record import record
    from fightdemo.game.models import load_models
    from fightdemo.game.rules import rules_from_dict
    from fightdemo.game.runner import run
    from fightdemo.input.replay import script_toml
    from fightdemo.input.script import ScriptInput
    from tests.test_game_match import ONE_HIT, SHORT

    models = load_models(threads=1)
    rules = rules_from_dict({"match": {**SHORT, "health": 5.0, "end_seconds": 2.0}})
    script = tmp_path / "one_hit.toml"
    script.write_text(script_toml({**ONE_HIT, "fighter2": [{"at": 2.5, "ai": True}]}))
    ran = run(ScriptInput(script), models, rules=rules, replay=tmp_path / "replay.toml")
    rec = record(tmp_path / "replay.toml", tmp_path / "frames", models, size=(160, 90), progress=False, rules=rules)
    assert rec["motion_sha256"] == ran["motion_sha256"] and rec["motion_frames"] == ran["frames"]
    assert rec["images"] > rec["steps"]  # the KO slow-down shows the steps after the KO over more images
    # a KO ends it (with the learned avoidance the default this script ends in a double KO)
    assert rec["result"] == ran["match"]["result"] and "KO)" in rec["result"]
