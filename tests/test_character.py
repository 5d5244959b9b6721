import numpy as np
import pytest

from fightdemo import character as ch
from fightdemo import ik, quat, rotmat
from fightdemo.features import pose as pose_features
from fightdemo.features import world_frames
from fightdemo.layering import R_POS, Series
from fightdemo.layout import FWD, GENERATOR_INPUT, GENERATOR_OUTPUT, POS, PRESENT, UP
from fightdemo.mocap.bvh import read_bvh, write_bvh
from fightdemo.skeleton import CANONICAL, KEY_JOINTS, TOE_HEIGHT, fk
from tests.synthetic import walk_motion

X, Y, Z = np.eye(3)
J = {n: i for i, n in enumerate(CANONICAL.names)}
CONTACT_FIELDS = GENERATOR_OUTPUT.part("contacts").fields


def bone_lengths(pos: np.ndarray) -> np.ndarray:
    par = np.array(CANONICAL.parents[1:])
    return np.linalg.norm(pos[..., 1:, :] - pos[..., par, :], axis=-1)


def crouch_state(bend: float = 0.3) -> ch.CharacterState:
    """Standing with both knees bent, feet flat, toes on the floor."""
    rot = quat.identity((len(CANONICAL.names),))
    for s in "LR":
        rot[J[f"UpperLeg_{s}"]] = quat.from_axis_angle(X, -bend)
        rot[J[f"LowerLeg_{s}"]] = quat.from_axis_angle(X, 2 * bend)
        rot[J[f"Foot_{s}"]] = quat.from_axis_angle(X, -bend)
    grot, gpos = fk(CANONICAL.parents, CANONICAL.offsets, rot, np.zeros(3))
    gpos[:, 1] += TOE_HEIGHT - gpos[J["Toes_L"], 1]
    pose = ch.pose_vector(grot, gpos, np.zeros_like(gpos), np.zeros(3), 0.0)
    return ch.initial_state(pose)


def output(pose: np.ndarray, root_update=(0.0, 0.0, 0.0), contacts=()) -> np.ndarray:
    y = GENERATOR_OUTPUT.empty(dtype=float)
    GENERATOR_OUTPUT.set(y, "pose", pose)
    GENERATOR_OUTPUT.set(y, "root_update", np.asarray(root_update, dtype=float))
    c = np.zeros(len(CONTACT_FIELDS))
    c[[CONTACT_FIELDS.index(n) for n in contacts]] = 1.0
    GENERATOR_OUTPUT.set(y, "contacts", c)
    return y


def test_zero_update_with_the_current_pose_keeps_the_character_still():
    for s0 in (ch.initial_state(), crouch_state()):
        s = s0
        for _ in range(20):
            s = ch.update(s, output(s.pose, contacts=("Foot_L", "Foot_R")))
        assert np.allclose(s.positions, s0.positions, atol=1e-9) and np.allclose(s.root_pos, 0)
        assert np.allclose(np.abs(np.sum(s.rotations * s0.rotations, axis=-1)), 1, atol=1e-9)
        assert s.frame == 20 and s.feet.locked.all()


def test_root_update_moves_the_root_along_its_heading():
    s = ch.initial_state()
    for _ in range(30):
        s = ch.update(s, output(s.pose, (0.0, 0.05, 0.0)))
    assert np.allclose(s.root_pos, [0, 0, 1.5]) and np.isclose(s.positions[J["Hips"], 2], 1.5)
    s = ch.initial_state(root_yaw=np.pi / 2)
    for _ in range(30):
        s = ch.update(s, output(s.pose, (0.0, 0.05, 0.0)))
    assert np.allclose(s.root_pos, [1.5, 0, 0])
    s = ch.initial_state()
    for _ in range(10):
        s = ch.update(s, output(s.pose, (0.0, 0.0, 0.02)))
    assert np.isclose(s.root_yaw, 0.2) and np.isclose(quat.yaw(s.rotations[J["Hips"]]), 0.2)


def test_bone_lengths_stay_exact_with_inconsistent_predictions():
    rng = np.random.default_rng(1)
    s0 = crouch_state()
    errors = {}
    for w in (0.0, 0.5, 1.0):
        s = s0
        err = []
        for _ in range(5):
            p = s0.pose.copy()
            p[:, POS] += rng.normal(scale=0.05, size=(len(p), 3))
            p[:, FWD] += rng.normal(scale=0.2, size=(len(p), 3))
            p[:, UP] += rng.normal(scale=0.2, size=(len(p), 3))
            s = ch.update(s, output(p, contacts=("Foot_L",)), swing=w)
            assert np.allclose(bone_lengths(s.positions), CANONICAL.bone_lengths[1:], atol=1e-6)
            assert np.allclose(
                s.positions, ik.fk_global(CANONICAL.parents, CANONICAL.offsets, s.rotations, s.positions[0]), atol=1e-9
            )
            assert np.allclose(np.linalg.norm(s.rotations, axis=-1), 1)
            arms = [J[n] for n in CANONICAL.names if "Arm" in n or "Hand" in n]
            err.append(
                np.linalg.norm(
                    s.positions[arms] - ch.pose_from_vector(p, s.root_pos, s.root_yaw)[1][arms], axis=-1
                ).mean()
            )
        errors[w] = np.mean(err)
    assert errors[0.5] < errors[0.0]  # swing corrections pull towards the predicted positions
    assert errors[0.5] < errors[1.0]  # full swing copies every noisy bone direction: errors add up along the chain


def test_full_swing_aligns_arm_bones_with_the_predicted_positions():
    rng = np.random.default_rng(2)
    s0 = crouch_state()
    p = s0.pose.copy()
    p[:, POS] += rng.normal(scale=0.05, size=(len(p), 3))
    s = ch.update(s0, output(p), swing=1.0)
    pred = ch.pose_from_vector(p, s.root_pos, s.root_yaw)[1]
    for a, b in (("UpperArm_L", "LowerArm_L"), ("LowerArm_R", "Hand_R"), ("Neck", "Head")):
        got, want = s.positions[J[b]] - s.positions[J[a]], pred[J[b]] - pred[J[a]]
        assert np.allclose(got / np.linalg.norm(got), want / np.linalg.norm(want), atol=1e-9)


def test_swing_between_and_swing_matrix():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    a[0], b[0] = [1.0, 0, 0], [-2.0, 0, 0]  # opposite
    ua, ub = a / np.linalg.norm(a, axis=-1, keepdims=True), b / np.linalg.norm(b, axis=-1, keepdims=True)
    assert np.allclose(quat.rotate(ik.swing_between(a, b), ua), ub)
    assert np.allclose(np.einsum("nij,nj->ni", rotmat.swing(a, b), ua), ub)
    half = np.einsum("nij,nj->ni", rotmat.swing(a, b, 0.5), ua)
    assert np.allclose(np.sum(half * ua, -1), np.sum(half * ub, -1))
    assert np.allclose(ik.cross(a, b), np.cross(a, b))  # the fast cross product equals numpy's


def test_two_bone_ik_reaches_and_straightens():
    rng = np.random.default_rng(4)
    n = 200
    a = rng.normal(size=(n, 3))
    b = a + rng.normal(size=(n, 3))
    c = b + rng.normal(size=(n, 3))
    l1, l2 = np.linalg.norm(b - a, axis=-1), np.linalg.norm(c - b, axis=-1)
    lo, hi = np.abs(l1 - l2), l1 + l2
    dist = lo + (hi - lo) * rng.uniform(0.02, 0.98, n)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    target = a + dist[:, None] * direction
    b2, c2 = ik.two_bone(a, b, c, target)
    assert np.allclose(c2, target, atol=1e-6)
    assert np.allclose(np.linalg.norm(b2 - a, axis=-1), l1, atol=1e-9) and np.allclose(
        np.linalg.norm(c2 - b2, axis=-1), l2, atol=1e-9
    )
    # the knee stays on the side of its current bend
    far = a + (hi + 0.5)[:, None] * direction
    b3, c3 = ik.two_bone(a, b, c, far)
    assert np.allclose(c3, a + hi[:, None] * direction, atol=1e-9)
    assert np.allclose(b3, a + l1[:, None] * direction, atol=1e-6)  # straight towards the target
    # rotations follow the bones
    qa, qb = quat.normalize(rng.normal(size=(n, 4))), quat.normalize(rng.normal(size=(n, 4)))
    off1 = quat.rotate(quat.inv(qa), b - a)
    off2 = quat.rotate(quat.inv(qb), c - b)
    qa2, qb2, b4, c4 = ik.two_bone_rotations(qa, qb, a, b, c, target)
    assert np.allclose(a + quat.rotate(qa2, off1), b4) and np.allclose(b4 + quat.rotate(qb2, off2), c4)
    # a straight chain bends towards the hint
    a0, b0, c0 = np.zeros(3), np.array([0, -1.0, 0]), np.array([0, -2.0, 0])
    b5, c5 = ik.two_bone(a0, b0, c0, np.array([0, -1.5, 0]), hint=np.array([0, 0, 1.0]))
    assert b5[2] > 0.5 and np.allclose(c5, [0, -1.5, 0])


def test_a_locked_foot_stays_put_while_the_prediction_slides():
    s0 = crouch_state()
    s = ch.update(s0, output(s0.pose, contacts=("Foot_L", "Foot_R")))
    foot_l, foot_r = s.positions[J["Foot_L"]].copy(), s.positions[J["Foot_R"]].copy()
    for k in range(1, 11):  # the whole predicted body slides 5 cm forward; only the left foot is in contact
        p = s0.pose.copy()
        p[:, POS] += [0.0, 0.0, 0.005 * k]
        s = ch.update(s, output(p, contacts=("Foot_L",)))
        assert np.linalg.norm(s.positions[J["Foot_L"]] - foot_l) < 1e-3
        assert np.allclose(bone_lengths(s.positions), CANONICAL.bone_lengths[1:], atol=1e-6)
    assert np.isclose(s.positions[J["Foot_R"], 2] - foot_r[2], 0.05, atol=1e-6)
    assert np.isclose(s.positions[J["Hips"], 2], s0.positions[J["Hips"], 2] + 0.05)
    assert s.feet.locked.tolist() == [True, False]
    # contact ends: the lock fades out over release_frames and the foot rejoins the prediction (over the floor: a
    # foot that moves is lifted with its speed, so it steps there instead of sliding)
    free = ch.update(ch.update(s0, output(p, contacts=())), output(p, contacts=())).positions[J["Foot_L"]]
    gaps, heights = [], []
    for _ in range(4):
        s = ch.update(s, output(p), release_frames=4)
        gaps.append(np.linalg.norm((s.positions[J["Foot_L"]] - free)[[0, 2]]))
        heights.append(s.positions[J["Foot_L"], 1] - free[1])
    assert gaps[0] > gaps[1] > gaps[2] > 1e-4 and gaps[3] < 1e-9 and s.feet.weight.tolist() == [0.0, 0.0]
    assert min(heights[:3]) > 0.0  # lifted while it moves


def test_a_lock_drifting_too_far_is_released_then_held_again_where_the_foot_stands():
    s0 = crouch_state()
    s = ch.update(s0, output(s0.pose, contacts=("Foot_L",)))
    locked = []
    for k in range(1, 9):  # 4 cm per frame: past 15 cm the lock lets go, fades over 4 frames, then holds again
        p = s0.pose.copy()
        p[:, POS] += [0.0, 0.0, 0.04 * k]
        s = ch.update(s, output(p, contacts=("Foot_L",)), drift=0.15, release_frames=4.0)
        locked.append(bool(s.feet.locked[0]))
    assert locked == [True, True, True, False, False, False, False, True]
    assert np.isclose(s.positions[J["Foot_L"], 2] - s0.positions[J["Foot_L"], 2], 0.32, atol=1e-6)
    assert np.isclose(s.feet.target[0, 2] - s0.positions[J["Foot_L"], 2], 0.32, atol=1e-6)


def test_a_locked_foot_keeps_its_rotation():
    s0 = crouch_state()
    s = ch.update(s0, output(s0.pose, contacts=("Foot_L",)))
    held = s.rotations[J["Foot_L"]].copy()
    p = s0.pose.copy()
    turn = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.3)  # the prediction turns the planted foot by 17 degrees
    p[J["Foot_L"], FWD] = quat.rotate(turn, p[J["Foot_L"], FWD])
    s = ch.update(s, output(p, contacts=("Foot_L",)), swing=0.0)
    assert s.feet.locked[0] and np.allclose(np.abs(s.rotations[J["Foot_L"]] @ held), 1.0, atol=1e-9)


def test_ground_clamp_keeps_feet_above_the_floor():
    s0 = ch.initial_state()
    p = s0.pose.copy()
    p[:, POS] -= [0.0, 0.10, 0.0]  # the prediction sinks 10 cm
    tilt = quat.from_axis_angle(X, 0.6)  # and points the right foot down
    p[J["Foot_R"], FWD] = quat.rotate(tilt, p[J["Foot_R"], FWD])
    p[J["Foot_R"], UP] = quat.rotate(tilt, p[J["Foot_R"], UP])
    s = ch.update(s0, output(p), swing=0.0)
    ankles, toes = s.positions[[J["Foot_L"], J["Foot_R"]], 1], s.positions[[J["Toes_L"], J["Toes_R"]], 1]
    assert np.all(ankles >= ch.ANKLE_HEIGHT - 1e-9) and np.all(toes >= TOE_HEIGHT - 1e-9)
    assert np.isclose(toes[1], TOE_HEIGHT) and np.isclose(ankles[0], ch.ANKLE_HEIGHT)
    assert np.isclose(s.positions[J["Hips"], 1], s0.positions[J["Hips"], 1] - 0.10)
    assert np.allclose(bone_lengths(s.positions), CANONICAL.bone_lengths[1:], atol=1e-6)
    assert s.positions[J["LowerLeg_L"], 2] > s0.positions[J["LowerLeg_L"], 2] + 0.05  # the knees bend forward


def test_initial_state_from_a_dataset_pose_vector():
    m = walk_motion(2.0)
    f = world_frames(m)
    i = 20
    p = pose_features(f, np.array([i]))[0]
    s = ch.initial_state(p, f.root.pos[i], float(f.root.yaw[i]))
    assert np.allclose(s.positions, f.pos[i], atol=1e-6)
    assert np.array_equal(s.pose, p) and np.allclose(s.root_pos, f.root.pos[i])


def test_generator_input_takes_the_past_from_the_history():
    s = ch.initial_state()
    for _ in range(40):
        s = ch.update(s, output(s.pose, (0.0, 0.05, 0.0)))
    past_root, past_keys = ch.past_control(s)
    offsets = -(ch.HISTORY_FRAMES - 1) + ch.PAST_SAMPLES  # frames i-29 .. i-4
    assert np.allclose(past_root[:, R_POS], np.stack([np.zeros(PRESENT), 0.05 * offsets], -1))
    hips = KEY_JOINTS.index("Hips")
    assert np.allclose(past_keys[:, hips, POS], s.pose[J["Hips"], POS] + np.outer(0.05 * offsets, Z))
    future = Series(np.zeros((7, 8)), np.tile(s.pose[[J[n] for n in KEY_JOINTS]], (7, 1, 1)))
    x = ch.generator_input(s, future)
    assert x.shape == (GENERATOR_INPUT.size,) and x.dtype == np.float32
    assert np.allclose(GENERATOR_INPUT.get(x, "control_root")[:PRESENT], past_root, atol=1e-6)
    assert np.allclose(GENERATOR_INPUT.get(x, "control_keys")[PRESENT:], future.keys, atol=1e-6)
    assert np.allclose(GENERATOR_INPUT.get(x, "pose"), s.pose, atol=1e-6)
    assert np.allclose(GENERATOR_INPUT.get(x, "gating"), 0, atol=1e-6)


def test_corrected_feedback_describes_the_shown_pose():
    s0 = crouch_state()
    p = s0.pose.copy()
    p[:, POS] += np.random.default_rng(5).normal(scale=0.03, size=(len(p), 3))
    s = ch.update(s0, output(p, (0.01, 0.02, 0.1), contacts=("Foot_L",)), feedback="corrected")
    assert np.allclose(
        s.pose, ch.pose_vector(s.rotations, s.positions, (s.positions - s0.positions) * 30, s.root_pos, s.root_yaw)
    )
    assert np.array_equal(ch.update(s0, output(p)).pose, p)
    with pytest.raises(ValueError, match="feedback"):
        ch.update(s0, output(p), feedback="mine")


def test_to_bvh_round_trip(tmp_path):
    s = crouch_state()
    states = [s]
    rng = np.random.default_rng(6)
    for k in range(12):
        p = s.pose.copy()
        p[:, POS] += rng.normal(scale=0.02, size=(len(p), 3))
        s = ch.update(s, output(p, (0.0, 0.03, 0.05), contacts=("Foot_L",) if k < 6 else ("Foot_R",)))
        states.append(s)
    path = tmp_path / "out.bvh"
    write_bvh(path, ch.to_bvh(states))
    b = read_bvh(path)
    assert b.names == list(CANONICAL.names) and b.frames == len(states) and np.isclose(b.fps, 30)
    rot, pos = b.local_transforms()
    _, gpos = fk(b.parents, b.offsets, rot, pos[:, 0])
    assert np.abs(gpos - np.stack([st.positions for st in states])).max() < 1e-4
    arrays = ch.to_bvh(
        (np.stack([st.rotations for st in states]), np.stack([st.positions for st in states])), scale=100.0
    )
    assert np.allclose(arrays.offsets, CANONICAL.offsets * 100)


def test_history_push_matches_concatenation_through_ring_wraps_branches_and_replaced_arrays():
    from dataclasses import replace

    rng = np.random.default_rng(3)
    h0 = ch.initial_state().history
    n = len(h0.root_yaw)

    def pushed(h, row):
        return h.push(row[:3], float(row[3]), row[4:7], float(row[7]), row[8:].reshape(h.keys.shape[1:]))

    def concatenated(h, row):
        return [
            np.concatenate((a[1:], b[None]))
            for a, b in zip(
                (h.root_pos, h.root_yaw, h.root_vel, h.length, h.keys),
                (row[:3], row[3], row[4:7], row[7], row[8:].reshape(h.keys.shape[1:])),
                strict=True,
            )
        ]

    h, rows = h0, rng.standard_normal((5 * n, 8 + h0.keys[0].size))
    for i, row in enumerate(rows):
        expected = concatenated(h, row)
        if i % 17 == 5:  # a branch: the same history pushed twice, the first result kept
            other = pushed(h, rows[0])
            h = pushed(h, row)
            assert not np.array_equal(other.keys, h.keys) and np.array_equal(
                other.keys[-1], rows[0][8:].reshape(h.keys.shape[1:])
            )
        elif i % 23 == 7:  # arrays replaced (as combat.shift_character does)
            h = pushed(replace(h, root_pos=h.root_pos + 0.0), row)
        else:
            h = pushed(h, row)
        for a, b in zip((h.root_pos, h.root_yaw, h.root_vel, h.length, h.keys), expected, strict=True):
            assert np.array_equal(a, b)


def test_plain_float_kinematics_equal_the_vectorised_versions():
    rng = np.random.default_rng(5)
    a, c, t = rng.standard_normal((3, 64, 3))
    pole, hint = rng.standard_normal((2, 64, 3))
    t[:8] = a[:8] + (c[:8] - a[:8]) * 0.7  # straight chains along the target line: the hint, then any perpendicular
    pole[:8] = c[:8] - a[:8]
    hint[:4] = pole[:4]
    t[8] = a[8]  # target at the root
    l1, l2 = rng.uniform(0.2, 0.6, (2, 64))
    b_ref, c_ref = ik.two_bone_lengths(a, c, l1, l2, t, pole, hint)
    for k in range(64):
        b_new, c_new = ik.two_bone_floats(
            a[k].tolist(), c[k].tolist(), float(l1[k]), float(l2[k]), t[k].tolist(), pole[k].tolist(), hint[k].tolist()
        )
        assert b_new == b_ref[k].tolist() and c_new == c_ref[k].tolist()
    u, v = rng.standard_normal((2, 16, 3))
    v[:3] = u[:3] * 2.0  # parallel
    assert np.array_equal(rotmat.swing_floats(u.tolist(), v.tolist()), rotmat.swing(u, v))
    assert np.array_equal(rotmat.swing_pairs(np.stack([u, v], axis=1), 0.5), rotmat.swing(u, v, 0.5))
    v[5] = -u[5]  # opposite
    assert np.array_equal(rotmat.swing_floats(u.tolist(), v.tolist()), rotmat.swing(u, v))
    for k in range(16):
        assert np.array_equal(rotmat.axes_matrix_floats(u[k].tolist(), v[k].tolist()), rotmat.axes_matrix(u[k], v[k]))


def test_solve_legs_puts_the_feet_on_reachable_targets_with_exact_bones():
    s = crouch_state(0.3)
    m = quat.to_matrix(s.rotations)
    feet = s.positions[[J["Foot_L"], J["Foot_R"]]]
    targets = feet + np.array([[0.05, 0.0, 0.04], [-0.03, 0.02, -0.05]])  # a few cm: within the bent legs' reach
    m2, pos2 = ch.solve_legs(m, s.positions, targets)
    assert np.allclose(pos2[[J["Foot_L"], J["Foot_R"]]], targets, atol=1e-9)
    assert np.allclose(bone_lengths(pos2), bone_lengths(s.positions), atol=1e-12)
    assert np.array_equal(m2[J["Foot_L"]], m[J["Foot_L"]]) and np.array_equal(
        pos2[:13], s.positions[:13]
    )  # feet keep their rotation, the body stays
    assert not np.shares_memory(pos2, s.positions)  # new arrays: the inputs are untouched
