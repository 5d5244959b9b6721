"""The compiled kernels (fightdemo.kernels) against the numpy code they replace in the step."""

from dataclasses import replace

import numpy as np
import pytest

from fightdemo import kernels, quat, rotmat
from fightdemo.control import locomotion as L
from fightdemo.control.phases import advance
from fightdemo.control.spring import angle_spring, halflife_to_damping, velocity_spring
from fightdemo.layering import history_in_root_space

RNG = np.random.default_rng(7)


def _numpy_rotate(q, v):
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


@pytest.mark.parametrize("qs,vs", [((50, 1, 1, 4), (50, 7, 11, 3)), ((11, 4), (3,)), ((2, 21, 4), (2, 21, 3))])
def test_rotate_is_bit_for_bit_the_numpy_arithmetic(qs, vs):
    q, v = quat.normalize(RNG.standard_normal(qs)), RNG.standard_normal(vs)
    assert np.array_equal(quat.rotate(q, v), _numpy_rotate(q, v))
    q32, v32 = q.astype(np.float32), v.astype(np.float32)  # float32 stays in numpy, in float32
    assert quat.rotate(q32, v32).dtype == np.float32


def _world_samples(b, n):
    return (
        RNG.standard_normal((b, n, 3)),
        RNG.uniform(-7, 7, (b, n)),
        RNG.standard_normal((b, n, 3)),
        np.cumsum(RNG.uniform(0, 0.1, (b, n)), axis=1),
        RNG.standard_normal((b, n, 11, 12)),
        RNG.standard_normal((b, 3)),
        RNG.uniform(-7, 7, b),
    )


def test_root_spaces_match_history_in_root_space():
    pos, yaw_s, vel, length, keys, origin, yaw = _world_samples(3, 7)
    now = length[:, -1]
    want_root, want_keys = history_in_root_space(pos, yaw_s, vel, length, keys, origin, yaw, now)
    to_root = rotmat.yaw_matrices(yaw)
    root, got_keys = np.empty_like(want_root), np.empty_like(want_keys)
    kernels.root_space.root_space(pos, yaw_s, vel, length, to_root, origin, yaw, now, root)
    kernels.root_space.keys_root_space(keys, to_root, origin, got_keys)
    np.testing.assert_allclose(root, want_root, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_keys, want_keys, rtol=0, atol=1e-12)


def test_spring_roots_match_the_springs_and_root_space():
    b = 3
    pos, yaw, vel, acc, goal = (RNG.standard_normal((b, 3)) for _ in range(5))
    yaw, rate, facing, now = RNG.uniform(-3, 3, b), RNG.standard_normal(b), RNG.uniform(-9, 9, b), RNG.uniform(0, 9, b)
    p, v, a = velocity_spring(pos, vel, acc, goal, L.VELOCITY_HALFLIFE, L.SUB_TIMES)
    y, r = angle_spring(yaw, rate, facing, L.FACING_HALFLIFE, L.SUB_TIMES)
    d = np.linalg.norm(p[:, 1:] - p[:, :-1], axis=-1)
    steps = np.concatenate([np.zeros((b, 1)), np.cumsum(d, axis=1)], axis=1)
    want, _ = history_in_root_space(
        p[:, L.PICK], y[:, L.PICK], v[:, L.PICK], now[:, None] + steps[:, L.PICK], None, pos, yaw, now
    )
    y_v, y_a = halflife_to_damping(L.VELOCITY_HALFLIFE) / 2, halflife_to_damping(L.FACING_HALFLIFE) / 2
    e_v, e_a = np.exp(-y_v * L.SUB_TIMES), np.exp(-y_a * L.SUB_TIMES)
    out = np.empty_like(want)
    v1, a1, r1 = kernels.locomotion.spring_roots(
        pos, yaw, vel, acc, goal, rate, facing, now, rotmat.yaw_matrices(yaw), y_v, e_v, y_a, e_a, L.SUB_TIMES,
        np.arange(len(L.SUB_TIMES))[L.PICK], out,
    )  # fmt: skip
    np.testing.assert_allclose(out, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v1, v[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a1, a[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r1, r[:, 1], rtol=0, atol=1e-12)


def test_drive_kickstart_and_phase_advance_match_the_numpy_code():
    fr = RNG.standard_normal((3, 7, 8))
    drive = np.array([[0.0, 0.0], [0.3, -0.2], [1.0, 0.5]])  # the first fighter undriven: copied as it is
    out = np.empty_like(fr)
    kernels.locomotion.drive_future(fr, drive, L.FUTURE_TIMES, out)
    np.testing.assert_allclose(out, L.driven(fr, drive), rtol=0, atol=1e-12)
    assert np.array_equal(out[0], fr[0])
    phases = RNG.standard_normal((4, 13, 2, 2)) * np.array([1.0, 0.01, 0.01, 2.0])[:, None, None, None]
    speed = np.array([1.0, 1.3, 0.0, 0.5])  # strong, still (feet put half a cycle apart), no floor, above the floor
    raised = np.empty_like(phases)
    kernels.locomotion.kickstart(phases, L.KICKSTART * L.PHASE_AMPLITUDE_PER_SPEED * speed, raised)
    np.testing.assert_allclose(raised, L.kickstart_phases(phases, speed), rtol=0, atol=1e-12)
    assert np.array_equal(raised[2], phases[2])
    vec, pred = RNG.standard_normal((3, 2, 2)), RNG.standard_normal((3, 2, 2))
    delta, trust = RNG.uniform(0, 0.05, (3, 2)), np.array([[0.5, 0.5], [0.0, 0.5], [0.5, 0.0]])
    got = np.empty_like(vec)
    kernels.locomotion.advance_phases(vec, delta, pred, trust, got)
    np.testing.assert_allclose(got, advance(vec, delta, pred, trust), rtol=0, atol=1e-12)


def test_pull_root_and_phase_step_match_the_numpy_code():
    root, fr = RNG.standard_normal((2, 7, 8)), RNG.standard_normal((2, 7, 8))
    want = root.copy()
    want[..., :6] = 0.5 * want[..., :6] + 0.5 * fr[..., :6]
    want[..., 2:4] /= np.maximum(np.hypot(want[..., 2:3], want[..., 3:4]), 1e-9)
    kernels.locomotion.pull_root(root, fr, 0.5)
    np.testing.assert_allclose(root, want, rtol=0, atol=1e-12)
    history, pred = RNG.standard_normal((2, 31, 2, 2)), RNG.standard_normal((2, 2, 2))
    delta, floor = np.array([[0.01, 0.04], [0.03, 0.03]]), np.array([0.02, 0.0])  # fighter 1's left foot too slow
    slow = delta < floor[:, None]
    present = advance(history[:, -1], np.where(slow, floor[:, None], delta), pred, np.where(slow, 0.0, 0.5))
    out = np.empty_like(history)
    kernels.locomotion.phase_step(history, delta, pred, floor, 0.5, out)
    assert np.array_equal(out[:, :-1], history[:, 1:])
    np.testing.assert_allclose(out[:, -1], present, rtol=0, atol=1e-12)


def test_character_pose_matches_the_numpy_pipeline():
    """Root update, world axes, Gram-Schmidt, the bone swing and FK against rotmat/character's numpy functions."""
    from fightdemo import character as C

    b, rng = 3, np.random.default_rng(3)
    pred = rng.standard_normal((b, C.N_JOINTS, 12))
    root_pos, root_yaw = rng.standard_normal((b, 3)) * [1, 0, 1], rng.uniform(-4, 4, b)
    update = rng.standard_normal((b, 3)) * 0.05
    m, pos = np.empty((b, C.N_JOINTS, 3, 3)), np.empty((b, C.N_JOINTS, 3))
    wpos, world, keys = np.empty((b, C.N_JOINTS, 3)), np.empty((b, C.N_JOINTS, 4, 3)), np.empty((b, 11, 12))
    new_pos, new_yaw = kernels.character.character_pose(
        pred, root_pos, root_yaw, update, C.PARENTS_ARR, C.OFFSETS, C.SWUNG, 0.5, C.KEY_INDEX, m, pos, wpos, world, keys
    )
    c, s = np.cos(root_yaw), np.sin(root_yaw)
    x = root_pos[:, 0] + c * update[:, 0] + s * update[:, 1]
    want_pos = np.stack([x, 0 * c, root_pos[:, 2] - s * update[:, 0] + c * update[:, 1]], 1)
    want_yaw = root_yaw + update[:, 2]
    to_world = np.swapaxes(rotmat.yaw_matrices(want_yaw), 1, 2)
    want_world = (pred.reshape(b, -1, 3) @ to_world).reshape(b, C.N_JOINTS, 4, 3)
    want_wpos = want_world[:, :, 0] + want_pos[:, None]
    want_m = rotmat.axes_matrix(want_world[:, :, 1], want_world[:, :, 2])
    mk = want_m[:, C.KEY_INDEX]
    want_keys = np.concatenate([want_wpos[:, C.KEY_INDEX], mk[..., 2], mk[..., 1], want_world[:, C.KEY_INDEX, 3]], -1)
    ms = want_m[:, C.SWUNG]
    bone = np.einsum("...jab,jb->...ja", ms, C.OFFSETS[C.SWUNG + 1])
    shown = want_wpos[:, C.SWUNG + 1] - want_wpos[:, C.SWUNG]
    want_m[:, C.SWUNG] = rotmat.swing_pairs(np.stack([bone, shown], axis=2), 0.5) @ ms
    for got, want in (
        (new_pos, want_pos),
        (new_yaw, want_yaw),
        (world, want_world),
        (keys, want_keys),
        (m, want_m),
        (pos, C.fk_matrices(want_m, want_wpos[:, 0])),
    ):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_quaternions_and_leg_ik_match_the_numpy_code():
    from fightdemo import character as C

    rng = np.random.default_rng(5)
    m = quat.to_matrix(quat.normalize(rng.standard_normal((40, 4))))
    m[0], m[1] = np.eye(3), np.diag([-1.0, -1.0, 1.0])  # w largest; a half turn (z largest)
    q = np.empty((40, 4))
    kernels.rotation.quaternions(m, q)
    np.testing.assert_allclose(q, quat.from_matrix(m), rtol=0, atol=1e-12)
    pose = C.initial_state(root_yaw=0.3)
    b = 2
    mm = np.broadcast_to(quat.to_matrix(pose.rotations), (b, C.N_JOINTS, 3, 3)).copy()
    pos = np.broadcast_to(pose.positions, (b, C.N_JOINTS, 3)).copy()
    targets = pos[:, C.FOOT] + rng.normal(0, 0.1, (b, 2, 3))
    targets[0, 0, 1] = -0.5  # below the floor: clamped to the ankle height
    lift = np.array([[0.0, 0.03], [0.06, 0.0]])
    want_m, want_pos = C.solve_legs(mm, pos, targets, lift)
    kernels.character.solve_legs(mm, pos, targets, lift, C.LEGS.start, C._TOE_OFFSETS, C.ANKLE_HEIGHT, C.TOE_HEIGHT)
    np.testing.assert_allclose(mm, want_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos, want_pos, rtol=0, atol=1e-12)
    assert pos[0, C.FOOT[0], 1] >= C.ANKLE_HEIGHT - 1e-12


def test_blend_keys_matches_the_numpy_blend():
    from fightdemo.layering import blend_keys, blend_keys_numpy

    a, b = RNG.standard_normal((5, 7, 12)), RNG.standard_normal((5, 7, 12))
    t = np.array([[0.3], [0.0], [1.0], [0.7], [0.5]])  # the ends give a and b as they are
    got = blend_keys(a, b, t)
    np.testing.assert_allclose(got, blend_keys_numpy(a, b, t), rtol=0, atol=1e-12)
    assert np.array_equal(got[1], a[1]) and np.array_equal(got[2], b[2])
    a32 = a.astype(np.float32)  # float32 clip series blend in numpy, as before
    assert np.array_equal(blend_keys(a32, a32 * 2, 0.4), blend_keys_numpy(a32, a32 * 2, 0.4))


def test_deepest_overlap_is_the_float_code():
    from fightdemo.game import colliders

    for _ in range(20):
        a, b = RNG.standard_normal((3, 2, 3)) * 0.3, RNG.standard_normal((4, 2, 3)) * 0.3
        b[0, 1] = b[0, 0]  # a point
        radii = RNG.uniform(0.1, 0.3, (3, 4))
        want = colliders.deepest_overlap(a.tolist(), b.tolist(), radii.tolist())
        assert kernels.contacts.deepest_overlap(a, b, radii) == want


@pytest.mark.parametrize("enabled", [True, False])
def test_feet_step_is_the_float_code(enabled):
    """The compiled foot locks are :func:`character._feet_step` bit for bit over frames of random contacts: onsets,
    holds, drifts past the limit, fades (where every held foot of the batch blends), and locks switched off."""
    from fightdemo.character import _FEET, FootLock, _feet_step, feet_step, initial_state

    rng = np.random.default_rng(3 + enabled)
    b = 5
    states = [initial_state(root_pos=np.array([k, 0.0, 0.0]), root_yaw=0.3 * k) for k in range(b)]
    ref = list(states)
    for frame in range(40):
        m = quat.to_matrix(quat.normalize(rng.normal(size=(b, 21, 4))))
        free = ref[0].positions[_FEET][None] + rng.normal(scale=0.1, size=(b, 2, 3))
        vel = rng.normal(size=(b, 2, 3))
        contact = rng.random((b, 2)) < (0.8 if frame % 10 < 6 else 0.1)
        m_ref, m_new = m.copy(), m.copy()
        locks_ref, targets_ref, lifts_ref = _feet_step(ref, m_ref, free, vel, contact, 1 / 30, enabled, 0.15, 1 / 4)
        locks, targets, lifts = feet_step(states, m_new, free, vel, contact, 1 / 30, enabled, 0.15, 1 / 4)
        assert np.array_equal(m_new, m_ref)
        assert np.array_equal(targets, np.reshape(targets_ref, (b, 2, 3))) and lifts.ravel().tolist() == lifts_ref
        for a, r in zip(locks, locks_ref, strict=True):
            assert isinstance(a, FootLock)
            for name in ("target", "weight", "locked", "contact", "rotation"):
                assert np.array_equal(getattr(a, name), getattr(r, name)), name
        pos = rng.normal(scale=0.05, size=(b, 21, 3)) + states[0].positions
        ref = [replace(s, feet=f, positions=p) for s, f, p in zip(ref, locks_ref, pos, strict=True)]
        states = [replace(s, feet=f, positions=p) for s, f, p in zip(states, locks, pos, strict=True)]
    assert not enabled or any(0 < w < 1 for lk in locks_ref for w in lk.weight)
