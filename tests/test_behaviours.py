"""One fighter on the shipped models, behaviour by behaviour: the motion itself is checked, not just that it runs.

Thresholds: speeds within 15% of the commanded ones (the issue's tolerance); foot skating under 40 cm/s, because
the mocap clips themselves measure 2-34 cm/s by the same metric (docs/layering_eval: idle + punch 2.2, kick + punch
10.3, walk + punch 22.6, punch + offset 34.2 for the naive layering of the raw clips).
"""

import numpy as np
import pytest

from fightdemo.control.spring import DEFAULT_SPEEDS
from fightdemo.evals.behaviours import (
    fidelity_summary,
    reach,
    root_space,
    simulate,
    speed,
    strike_fidelity,
    turn_commands,
)
from fightdemo.evals.layering import foot_skating
from fightdemo.game.models import load_models
from fightdemo.input.command import Command
from fightdemo.skeleton import CANONICAL

J = CANONICAL.index
SKATING_LIMIT = 40.0  # cm/s


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


def upright_and_exact(pos):
    assert np.all(pos[:, J("Head"), 1] > pos[:, J("Hips"), 1] + 0.3)
    bones = np.linalg.norm(pos[:, 1:] - pos[:, list(CANONICAL.parents[1:])], axis=-1)
    assert np.allclose(bones, CANONICAL.bone_lengths[1:], atol=1e-6)


@pytest.mark.parametrize(
    "name, move, sprint, goal",
    [
        ("walk", (0.0, 0.6), False, DEFAULT_SPEEDS.walk),
        ("run", (0.0, 1.0), False, DEFAULT_SPEEDS.run),
        ("sprint", (0.0, 1.0), True, DEFAULT_SPEEDS.sprint),
    ],
)
def test_locomotion_from_a_stand_reaches_the_commanded_speed_with_planted_feet(models, name, move, sprint, goal):
    pos, root, yaw, _ = simulate(models, [Command(move=move, sprint=sprint)] * 180)
    v = speed(root, 90, 179)
    assert abs(v - goal) < 0.15 * goal, f"{name}: {v:.2f} m/s for {goal}"
    assert abs(root[-1, 0]) < 0.25 * root[-1, 2]  # straight ahead (+Z)
    assert foot_skating(pos[90:]) < SKATING_LIMIT
    upright_and_exact(pos)


def test_tilting_sideways_sidesteps_without_turning(models):
    pos, root, yaw, _ = simulate(models, [Command(move=(0.6, 0.0))] * 180)
    d = root[179, [0, 2]] - root[90, [0, 2]]
    assert abs(speed(root, 90, 179) - DEFAULT_SPEEDS.walk) < 0.15 * DEFAULT_SPEEDS.walk
    assert d[0] < 0 and abs(d[1]) < 0.6 * abs(d[0])  # to the right (-X), within ~30 degrees of sideways
    assert np.all(np.abs(yaw) < 0.3)  # still facing +Z
    assert foot_skating(pos[90:]) < SKATING_LIMIT


def test_rolling_the_stick_turns_on_the_spot(models):
    pos, root, yaw, _ = simulate(models, turn_commands())  # two turns of the stick: the facing follows, the root stays
    assert abs(abs(yaw[-1] - yaw[0]) - 4 * np.pi) < 0.15 * 4 * np.pi
    assert np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]) < 0.3
    upright_and_exact(pos)


def test_releasing_the_stick_stops_and_idle_stands_still(models):
    pos, root, yaw, weights = simulate(models, [Command(move=(0.0, 1.0))] * 90 + [Command()] * 120)
    assert speed(root, 80, 89) > 1.5
    assert speed(root, 180, 209) < 0.1  # stopped within 3 s
    assert "locomotion" not in weights[-1] and weights[-1]["idle"] == 1.0
    pos, root, _, _ = simulate(models, [Command()] * 150)
    assert speed(root, 30, 149) < 0.05 and foot_skating(pos[30:]) < SKATING_LIMIT
    upright_and_exact(pos)


def test_every_strike_follows_its_clip(models):
    """Every punch and arm strike takes the hand at least 75 % as far from the chest as its clip does (measured
    0.83-1.13, median 0.94); every kick lifts the foot at least 40 % as high as its clip (measured 0.50-0.82: kicks are
    rare in the generator's training data)."""
    rows = strike_fidelity(models)
    s = fidelity_summary(rows)
    assert s["punch"]["moves"] >= 40 and s["kick"]["moves"] >= 15
    assert s["punch"]["ratio_min"] >= 0.75 and s["punch"]["ratio_median"] >= 0.9, s["punch"]
    assert s["kick"]["ratio_min"] >= 0.4, s["kick"]


def test_the_a_button_punches(models):
    pos, root, yaw, weights = simulate(models, [Command(punch=f == 10) for f in range(60)])  # the A button
    r = reach(pos, root, yaw)
    assert r[:10].max() < 0.35 < 0.40 < r.max()  # from the guard to a real extension
    assert any("punch" in w for w in weights) and "punch" not in weights[-1]  # played and blended out
    upright_and_exact(pos)


def test_kick_lifts_the_kicking_foot(models):
    pos, root, yaw, _ = simulate(models, [Command(kick=f == 10) for f in range(60)])
    feet = pos[:, [J("Foot_L"), J("Foot_R")], 1].max(axis=1)
    assert feet[:10].max() < 0.2 and feet.max() > 0.3
    upright_and_exact(pos)


def test_walk_punch_keeps_walking_while_the_arms_punch(models):
    """Two punches while walking, for four seeds (each draws other punches of the A button's 45): the legs and root
    keep walking (override: the punch owns arms, chest, head; measured 0.89-1.02 m/s), the hands reach out."""

    def out(pos, root, yaw):  # how far a hand gets from the chest, horizontally
        local = root_space(pos, root, yaw)
        d = local[:, [J("Hand_L"), J("Hand_R")]] - local[:, [J("Chest")]]
        return np.hypot(d[..., 0], d[..., 2]).max(axis=1)

    cmds = [Command(move=(0.0, 0.6), punch=f in (90, 125)) for f in range(160)]
    walking = out(*simulate(models, [Command(move=(0.0, 0.6))] * 160)[:3])[90:].max()  # the arms' swing while walking
    speeds = []
    for seed in range(4):
        pos, root, yaw, weights = simulate(models, cmds, seed=seed)
        speeds.append(speed(root, 90, 159))
        assert out(pos, root, yaw)[90:].max() > walking + 0.04
        assert foot_skating(pos[90:]) < SKATING_LIMIT
        assert any(w.get("punch", 0) == 1.0 and w.get("locomotion", 0) == 1.0 for w in weights)
    assert min(speeds) > 0.6 * DEFAULT_SPEEDS.walk and np.mean(speeds) > 0.7 * DEFAULT_SPEEDS.walk, speeds


def _kick_and_punch(models, kind, limb):
    return next(s for s in models.strikes if s.kind == kind and s.limb == limb)


def test_low_kick_by_a_downward_height_offset(models):
    kick = _kick_and_punch(models, "kick", "Foot_R")
    high, _, _, _ = simulate(models, [Command()] * 40, attack=("kick", kick))
    low, _, _, _ = simulate(models, [Command(aim=(0.0, -1.0))] * 40, attack=("kick", kick))
    assert low[:, J("Foot_R"), 1].max() < high[:, J("Foot_R"), 1].max() - 0.1


def test_right_stick_aims_the_punch(models):
    punch = [s for s in models.strikes if s.kind == "punch" and s.limb == "Hand_R"][3]
    hands = {}
    for aim in ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0)):
        pos, root, yaw, _ = simulate(models, [Command(aim=aim)] * 30, attack=("punch", punch))
        hands[aim] = root_space(pos, root, yaw)[5:25, J("Hand_R")].mean(axis=0)
    assert hands[(1.0, 0.0)][0] < hands[(0.0, 0.0)][0] - 0.1  # right
    assert hands[(-1.0, 0.0)][0] > hands[(0.0, 0.0)][0] + 0.1  # left
    assert hands[(0.0, 1.0)][1] > hands[(0.0, 0.0)][1] + 0.1  # up


def test_random_input_keeps_the_fighter_finite_upright_and_exact(models):
    """90 simulated seconds of the soak (``fightdemo soak`` runs ten minutes): no NaN, upright, bone lengths exact."""
    from fightdemo.evals.soak import soak

    r = soak(models, 90.0, fighters=1, seed=3)
    assert r["frames"] == 2700 and r["finite"]
    assert r["min_head_above_hips_m"] > 0.1 and r["max_bone_length_error_m"] < 1e-9
    assert len(r["rss_mb"]) == 3
