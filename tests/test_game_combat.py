"""Two fighters: capsule geometry, push-apart, targeting, avoidance and hit-reaction queries, the opponent AI."""

import numpy as np
import pytest

from fightdemo import quat
from fightdemo.character import initial_state
from fightdemo.control.attacks import Attack
from fightdemo.game import colliders, combat, targeting
from fightdemo.game.ai import AIState, ai_command
from fightdemo.game.avoidance import choose_avoidance
from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import load_models
from fightdemo.game.reactions import choose_reaction, getup_after
from fightdemo.skeleton import CANONICAL, KEY_JOINTS


@pytest.fixture(scope="module")
def models():
    return load_models(threads=1)


def _brute(s, t, n=401):
    u = np.linspace(0, 1, n)[None, :, None]
    ps = s[:, None, 0] + u * (s[:, None, 1] - s[:, None, 0])
    pt = t[:, None, 0] + u * (t[:, None, 1] - t[:, None, 0])
    return np.linalg.norm(ps[:, None, :, None] - pt[None, :, None, :], axis=-1).min(axis=(2, 3))


def test_segment_distances_match_brute_force():
    rng = np.random.default_rng(0)
    s, t = rng.normal(size=(30, 2, 3)), rng.normal(size=(20, 2, 3))
    t[0, 1] = t[0, 0]  # a point
    s[1, 1] = s[1, 0] + np.array([1.0, 0, 0])
    t[1] = s[1] + np.array([0, 0.3, 0])  # parallel, 0.3 apart
    d = colliders.segment_distances(s, t)
    bf = _brute(s, t)
    assert d.shape == (30, 20)
    assert np.all(d <= bf + 1e-9) and np.abs(d - bf).max() < 5e-3
    assert d[1, 1] == pytest.approx(0.3)


def test_segment_distance_is_segment_distances_to_the_bit():
    rng = np.random.default_rng(1)
    s, t = rng.normal(size=(60, 2, 3)), rng.normal(size=(40, 2, 3))
    t[0, 1] = t[0, 0]  # points
    s[2, 1] = s[2, 0]
    s[1, 1] = s[1, 0] + np.array([1.0, 0, 0])
    t[1] = s[1] + np.array([0, 0.3, 0])  # parallel
    one = [[colliders.segment_distance(p1, q1, p2, q2) for p2, q2 in t.tolist()] for p1, q1 in s.tolist()]
    assert np.array_equal(np.array(one), colliders.segment_distances(s, t))


def test_capsules_end_sites_are_the_rotated_offsets():
    rng = np.random.default_rng(2)
    rot = quat.normalize(rng.normal(size=(len(CANONICAL.names), 4)))
    pos = rng.normal(size=(len(CANONICAL.names), 3))
    caps = colliders.capsules(rot, pos)
    ends = pos[colliders._B_JOINT] + np.where(
        colliders._B_END[:, None], quat.rotate(rot[colliders._B_JOINT], colliders._END), 0.0
    )
    assert np.array_equal(caps[:, 0], pos[colliders._A]) and np.array_equal(caps[:, 1], ends)


def test_apart_only_when_no_capsule_pair_touches():
    rng = np.random.default_rng(3)
    said_apart = 0
    for _ in range(300):
        a, b = (
            rng.normal(scale=0.4, size=(16, 2, 3)),
            rng.normal(scale=0.4, size=(16, 2, 3)) + rng.normal(scale=1.0, size=3),
        )
        rows = colliders.STRIKING_INDEX["Hand_R"]
        if colliders.apart(a, b, rows):
            said_apart += 1
            assert colliders.penetration(a, b, rows).max() < 0.0
    assert 0 < said_apart < 300
    c = initial_state()
    caps = colliders.capsules(c.rotations, c.positions)
    assert not colliders.apart(caps, caps)


def test_sixteen_capsules_on_the_rest_pose():
    c = initial_state()
    caps = colliders.capsules(c.rotations, c.positions)
    assert caps.shape == (16, 2, 3) and len(colliders.RADII) == 16
    assert {colliders.REGIONS[r] for r in colliders.REGION} == {"head", "torso", "arms", "legs"}
    assert len(colliders.TORSO) == 3
    lengths = np.linalg.norm(caps[:, 1] - caps[:, 0], axis=1)
    assert np.all(lengths > 0.04)
    head = caps[colliders.NAMES.index("head")]
    assert head[1, 1] > head[0, 1] > caps[colliders.NAMES.index("chest"), 1, 1] - 0.1  # the head sits on the chest
    assert (
        caps[colliders.NAMES.index("hand_l"), 1, 0] > caps[colliders.NAMES.index("hand_l"), 0, 0]
    )  # left hand ends beyond the wrist


def test_torso_penetration_of_two_standing_fighters():
    a, b = initial_state(), initial_state(root_pos=np.array([0.0, 0.0, 0.2]), root_yaw=np.pi)
    ca, cb = (colliders.capsules(c.rotations, c.positions) for c in (a, b))
    assert combat.torso_penetration(ca, cb) == pytest.approx(0.30 - 0.2, abs=1e-6)  # hips capsules, radius 0.15 each
    far = initial_state(root_pos=np.array([0.0, 0.0, 1.0]), root_yaw=np.pi)
    assert combat.torso_penetration(ca, colliders.capsules(far.rotations, far.positions)) == pytest.approx(
        0.30 - 1.0, abs=1e-6
    )


def test_push_apart_separates_torsos_and_keeps_the_pose(models):
    fa = new_fighter(models, np.zeros(3), 0.0)
    fb = new_fighter(models, np.array([0.05, 0.0, 0.2]), np.pi, seed=1)
    ca, cb = (colliders.capsules(f.character.rotations, f.character.positions) for f in (fa, fb))
    na, nb, before, after, shift = combat.push_apart(fa, fb, ca, cb)
    assert before > 0.05 and after <= 0.0
    for old, new in ((fa, na), (fb, nb)):
        moved = new.character.positions - old.character.positions
        assert np.allclose(moved, moved[0]) and moved[0, 1] == 0.0  # rigid, on the floor
        assert np.allclose(new.character.root_pos - old.character.root_pos, moved[0])
    assert np.allclose(nb.character.positions - fb.character.positions, shift)
    assert np.allclose(
        na.character.positions - fa.character.positions, -(nb.character.positions - fb.character.positions)
    )


def _punch(models):
    return next(s for s in models.strikes if s.kind == "punch" and s.limb == "Hand_R")


def test_strike_weights_ramp_over_the_strike(models):
    s = _punch(models)
    w0 = targeting.strike_weights(Attack(s, 0))
    assert 0.0 <= w0[0] < 0.2 and w0.max() == pytest.approx(1.0)
    late = targeting.strike_weights(Attack(s, s.end - s.start))
    assert late[-1] == 0.0


def test_strike_tables_match_the_per_frame_formulas(models):
    s = _punch(models)
    f = models.clips.frames_of(s.clip)
    for frame in range(-1, s.end - s.start + 4):  # before, through and past the strike (it plays on while blending out)
        a = Attack(s, frame)
        now = min(s.start + frame, f.frames - 1)
        direct = quat.rotate(quat.inv(f.root.rot[now]), f.pos[s.peak, KEY_JOINTS.index("Hand_R")] - f.root.pos[now])
        assert np.array_equal(targeting.peak_in_root_space(models.clips, a, "Hand_R"), direct)
        assert np.array_equal(targeting.strike_weights(a), targeting._weights(s.start, s.peak, s.end, s.start + frame))


def test_redirect_brings_the_limb_onto_the_target(models):
    from fightdemo.control.attacks import attack_series
    from fightdemo.layering import Series

    s = _punch(models)
    a = Attack(s, 3)
    series = Series(*attack_series(models.clips, a))
    peak = targeting.peak_in_root_space(models.clips, a, "Hand_R")
    target = peak + np.array([0.25, -0.1, 0.2])
    aim = targeting.aim(models.clips, a, "Hand_R", target)
    out = targeting.redirect_attack(series, a, aim)
    j = KEY_JOINTS.index("Hand_R")
    w = targeting.strike_weights(a)
    k = int(np.argmax(w))
    moved = targeting._rotate_y(series.keys[k, j, :3], np.array(w[k] * aim.swing)) + w[k] * aim.shift
    assert np.allclose(out.keys[k, j, :3], moved)
    # at full weight the peak goes to the target pushed OVERSHOOT further along the horizontal direction to it
    flat = np.array([target[0], 0.0, target[2]])
    aimed = target + flat / np.linalg.norm(flat) * targeting.OVERSHOOT
    assert np.allclose(targeting._rotate_y(peak, np.array(aim.swing)) + aim.shift, aimed, atol=1e-9)
    assert np.linalg.norm(aim.shift) <= targeting.MAX_REACH + 1e-12


def test_rotate_samples_is_a_rotation(models):
    from fightdemo.layering import Series

    root, keys = models.clips.future(0, 10)
    s = Series(root, keys)
    angles = targeting.turn_angles(1.0)
    assert angles[0] == 0.0 and angles[-1] == pytest.approx(1.0)
    r = targeting.rotate_samples(s, angles)
    assert np.allclose(np.linalg.norm(r.keys[..., :3], axis=-1), np.linalg.norm(s.keys[..., :3], axis=-1))
    assert np.allclose(r.keys[..., 1], s.keys[..., 1]) and np.allclose(r.root[:, 7] - s.root[:, 7], angles)


@pytest.mark.parametrize("region", ["torso", "head"])
@pytest.mark.parametrize("angle", np.radians([0, 45, 90, 135, 180, 225, 270, 315]))
def test_hit_reaction_goes_the_way_of_the_impact(models, region, angle):
    """From any side, a stumble's (and a fall's) series takes the root the way of the impact within 45 degrees:
    the few clips' paths (back, left, right) are bent onto it; the facings stay the clip's."""
    from fightdemo.layout import ROOT_FIELDS

    px, pz, dx, dz = (ROOT_FIELDS.index(n) for n in ("px", "pz", "dx", "dz"))
    speed = 8.0 if region == "head" else 3.0
    v = np.array([np.sin(angle), 0.0, np.cos(angle)]) * speed
    play = choose_reaction(models.reactions, region, v)
    assert play.kind == ("fall" if region == "head" else "stumble")
    bent = play.series(models.clips).root
    plain, _ = models.clips.future(play.clip, play.frame + 1)
    end = bent[-1, [px, pz]]  # one second on
    assert np.linalg.norm(end) > 0.1 and end @ v[[0, 2]] / (np.linalg.norm(end) * speed) > np.cos(np.pi / 4)
    assert np.allclose(bent[:, [dx, dz]], plain[:, [dx, dz]])
    assert np.isclose(np.linalg.norm(end), np.linalg.norm(plain[-1, [px, pz]]))


def test_a_moving_defender_is_carried_less_far(models):
    v = np.array([0.0, 0.0, -3.0])
    still = choose_reaction(models.reactions, "torso", v)
    backing = choose_reaction(models.reactions, "torso", v, moving_local=np.array([0.0, 0.0, -1.0]))
    sideways = choose_reaction(models.reactions, "torso", v, moving_local=np.array([1.5, 0.0, 0.0]))
    assert still.turn != sideways.turn and backing.turn == pytest.approx(still.turn)


def test_head_hits_fall_and_get_up_from_the_falls_last_pose(models):
    from fightdemo.game.reactions import lying_features

    fall = choose_reaction(models.reactions, "head", np.array([0.0, 0.0, -6.0]))
    assert fall.kind == "fall" and models.clips.clips[fall.clip]["name"].startswith("Fall_")
    assert "Spin" not in models.clips.clips[fall.clip]["name"]
    assert choose_reaction(models.reactions, "legs", np.array([0.0, 0.0, -2.0])).kind == "stumble"
    up = getup_after(models.reactions, models.clips, fall)
    assert up.kind == "getup" and models.clips.clips[up.clip]["label"] == "getup"
    last = lying_features(
        models.clips, fall.clip, np.array([min(fall.end, models.clips.clips[fall.clip]["frames"]) - 1])
    )
    starts = [
        np.abs(lying_features(models.clips, g, np.array([0])) - last).max()
        for g in (models.reactions.getup_faceup, models.reactions.getup_facedown)
    ]
    entered = np.abs(lying_features(models.clips, up.clip, np.array([up.frame])) - last).max()
    assert entered <= min(starts)  # nearer the fall's last pose than either get-up's first frame


@pytest.mark.parametrize("attacker", [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)])
def test_avoidance_moves_away_from_the_attacker(models, attacker):
    a = np.array(attacker)
    play = choose_avoidance(models.avoidance, a, 1.2)
    assert models.clips.clips[play.clip]["label"] in ("dodge", "block")
    f = models.clips.frames_of(play.clip)
    from fightdemo import quat

    later = min(play.frame + 15, f.frames - 1)
    d = quat.rotate(quat.inv(f.root.rot[play.frame]), f.root.pos[later] - f.root.pos[play.frame])
    assert d[[0, 2]] @ a[[0, 2]] < 0


def test_ai_approaches_retreats_attacks_and_avoids():
    rng = np.random.default_rng(0)
    me = np.zeros(3)
    cmd, _ = ai_command(AIState(), me, np.array([0.0, 0.0, 3.0]), {}, False, rng)
    assert cmd.move[1] > 0.5 and not (cmd.punch or cmd.kick)  # walks in towards +Z
    cmd, _ = ai_command(AIState(), me, np.array([-0.5, 0.0, 0.0]), {}, False, rng)
    assert cmd.move[0] < 0  # backs off away from an opponent on its right (-X)
    cmd, st = ai_command(AIState(cooldown=1), me, np.array([0.0, 0.0, 1.1]), {}, False, rng)
    assert (cmd.punch or cmd.kick) and st.cooldown > 0
    cmd, _ = ai_command(AIState(cooldown=0), me, np.array([0.0, 0.0, 1.1]), {}, True, rng)
    assert not (cmd.punch or cmd.kick)  # busy: no new attack
    avoided = [
        ai_command(AIState(cooldown=50), me, np.array([0.0, 0.0, 1.1]), {"punch": 7}, False, np.random.default_rng(s))[
            0
        ].avoid
        for s in range(40)
    ]
    assert 5 < sum(avoided) < 35  # a seeded coin per incoming strike
    _, st = ai_command(AIState(cooldown=50), me, np.array([0.0, 0.0, 1.1]), {"punch": 7}, False, rng)
    again, _ = ai_command(st, me, np.array([0.0, 0.0, 1.1]), {"punch": 7}, False, rng)
    assert not again.avoid  # one decision per strike


def test_hit_joint_names_are_canonical():
    assert all(n in CANONICAL.names for n in ("Hand_L", "Hand_R", "Foot_L", "Foot_R"))
    # every striking capsule names the joint whose velocity and position a contact reports, the one it belongs to
    assert set(combat._LIMB_OF) == set(colliders.STRIKING["all"])
    for limb, caps in colliders.STRIKING.items():
        if limb != "all":
            assert {combat._LIMB_OF[c] for c in caps} == {limb}


def test_push_offset_follows_the_impact_and_fades():
    from fightdemo.game.reactions import MAX_PUSH, MIN_PUSH, PUSH_FRAMES, push_offset

    v = np.array([3.0, 1.0, -4.0])
    first = push_offset(v, 0)
    assert (
        first[1] == 0.0
        and first[[0, 2]] @ v[[0, 2]] > 0
        and first[0] * v[2] - first[2] * v[0] == pytest.approx(0.0, abs=1e-12)
    )
    assert MIN_PUSH <= np.linalg.norm(first) <= MAX_PUSH
    norms = [np.linalg.norm(push_offset(v, k)) for k in range(PUSH_FRAMES + 2)]
    assert all(a > b for a, b in zip(norms[:PUSH_FRAMES], norms[1 : PUSH_FRAMES + 1], strict=True)) and norms[-1] == 0.0


def test_capsules_of_many_fighters_are_each_fighters_capsules():
    rng = np.random.default_rng(5)
    rot = quat.normalize(rng.normal(size=(3, 21, 4)))
    pos = rng.normal(size=(3, 21, 3))
    many = colliders.capsules_many(rot, pos)
    assert many.shape == (3, 16, 2, 3)
    for k in range(3):
        assert np.array_equal(many[k], colliders.capsules(rot[k], pos[k]))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_series_transforms_are_the_numpy_code(models, dtype):
    """The turn about the root, a strike's redirect and a clip path's bend run compiled (kernels.series): bit for bit
    the numpy code they replaced, on a clip's float32 future and on float64 series."""
    from fightdemo.control.attacks import attack_series
    from fightdemo.game import matching

    rng = np.random.default_rng(11)
    root, keys = (np.asarray(v, dtype) for v in models.clips.future(3, 10))
    for keys_only in (False, True):
        angle = rng.normal(size=7)
        got, want = (
            targeting.rotate_arrays(root, keys, angle, keys_only),
            targeting.rotate_arrays_numpy(root, keys, angle, keys_only),
        )
        assert all(np.array_equal(g, w) and g.dtype == np.float64 for g, w in zip(got, want, strict=True))
    for limb in ("Hand_R", "Hand_L", "Foot_R"):
        s = next((s for s in models.strikes if s.limb == limb), _punch(models))
        for frame in (0, 3, 9):
            a = Attack(s, frame)
            r, k = (np.asarray(v, dtype) for v in attack_series(models.clips, a))
            peak = targeting.peak_in_root_space(models.clips, a, s.limb)
            aim = targeting.aim(models.clips, a, s.limb, peak + rng.normal(scale=0.3, size=3))
            got, want = targeting.redirect_arrays(r, k, a, aim), targeting.redirect_arrays_numpy(r, k, a, aim)
            assert np.array_equal(got.root, want.root) and np.array_equal(got.keys, want.keys)
    for turn in (0.4, -1.3, 2.9):
        got, want = matching.bend_path(root, keys, turn), matching.bend_path_numpy(root, keys, turn)
        assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))
