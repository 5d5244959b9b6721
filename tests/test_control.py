import numpy as np
import pytest

from fightdemo.control.clipdb import build_clipdb, load_clipdb, save_clipdb
from fightdemo.control.locomotion_data import locomotion_pairs
from fightdemo.control.phases import advance, foot_phase, phase_delta, phase_vectors
from fightdemo.control.spring import Speeds, angle_spring, stick_speed, velocity_spring
from fightdemo.layout import LOCOMOTION_INPUT, LOCOMOTION_OUTPUT
from fightdemo.mocap.bvh import write_bvh
from fightdemo.mocap.library import import_library
from fightdemo.skeleton import KEY_JOINTS
from tests.synthetic import canonical_bvh, punch_motion, walk_motion


def test_phase_advances_linearly_between_onsets_and_holds_at_rest():
    t = np.arange(200)
    contact = (t % 30) < 15  # a step every 30 frames
    contact[120:] = True  # then standing
    p = foot_phase(contact)
    assert np.allclose(p[30:60], np.arange(30) / 30)
    assert np.allclose(phase_delta(p)[30:110], 1 / 30, atol=1e-9)
    assert np.ptp(p[150:]) == 0.0  # holds while resting


def test_phase_vectors_vanish_standing_still_and_network_phase_stays_in_sync():
    assert np.allclose(phase_vectors(np.array([0.3, 0.7]), np.zeros(2)), 0)
    true = np.arange(100) / 30 % 1.0
    vec = phase_vectors(true[:1], np.ones(1))[0]
    for i in range(1, 100):  # a slightly wrong predicted delta, corrected by the predicted vector
        vec = advance(vec, np.array(1 / 30 * 1.1), phase_vectors(true[i : i + 1], np.ones(1))[0])
    angle = np.arctan2(vec[0], vec[1]) / (2 * np.pi) % 1.0
    assert abs(np.angle(np.exp(2j * np.pi * (angle - true[99])))) < 0.05


def test_velocity_spring_reaches_goal_and_integrates_consistently():
    t = np.linspace(0, 2.0, 201)
    pos, vel, _ = velocity_spring(np.zeros(3), np.zeros(3), np.zeros(3), np.array([0, 0, 2.0]), 0.2, t)
    assert np.allclose(vel[-1], [0, 0, 2.0], atol=1e-3)
    numeric = np.concatenate([[0.0], np.cumsum((vel[1:, 2] + vel[:-1, 2]) / 2 * np.diff(t))])
    assert np.allclose(pos[:, 2], numeric, atol=1e-3)


def test_angle_spring_takes_the_short_way():
    a, _ = angle_spring(3.0, 0.0, -3.0, 0.1, np.array([0.0, 1.0]))
    assert a[0] == pytest.approx(3.0) and a[1] == pytest.approx(-3.0 + 2 * np.pi, abs=1e-3)


def test_stick_speed_zones():
    s = Speeds()
    assert stick_speed(0.2, False) == 0.0 and stick_speed(0.5, False) == s.walk
    assert stick_speed(1.0, False) == s.run and stick_speed(1.0, True) == s.sprint


def test_locomotion_pairs_layout():
    x, y = locomotion_pairs(walk_motion(3.0))
    assert x.shape == (90, LOCOMOTION_INPUT.size) and y.shape == (90, LOCOMOTION_OUTPUT.size)
    traj = LOCOMOTION_INPUT.get(x, "trajectory")
    assert np.allclose(traj[45, 6:, 1], np.arange(0, 31, 5) / 30, atol=0.01)  # future root positions along +Z
    delta = LOCOMOTION_OUTPUT.get(y, "phase_delta")
    assert ((delta >= 0) & (delta < 1)).all()


@pytest.fixture
def library(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    write_bvh(raw / "Atk_Punch01.bvh", canonical_bvh(punch_motion("R")))
    write_bvh(raw / "Idle_Ready.bvh", canonical_bvh(punch_motion("L", seconds=1.0)))
    write_bvh(raw / "dataset-1_walk_normal_001.bvh", canonical_bvh(walk_motion(1.0)))
    import_library([raw], tmp_path / "clips", jobs=1, progress=False)
    return tmp_path / "clips"


def test_clipdb_future_series_and_round_trip(library, tmp_path):
    db = build_clipdb(library)
    assert sorted(c["label"] for c in db.clips) == ["idle", "punch"]  # walks are not reference clips
    k = db.find(label="punch")[0]
    root, keys = db.future(k, 0)
    assert root.shape == (7, 8) and keys.shape == (7, 11, 12)
    hand, chest = KEY_JOINTS.index("Hand_R"), KEY_JOINTS.index("Chest")
    reach = keys[:, hand, 2] - keys[:, chest, 2]
    assert reach[3] - reach[0] > 0.2  # half a second later the right fist is 25 cm further in front
    save_clipdb(db, tmp_path / "db.npz")
    again = load_clipdb(tmp_path / "db.npz")
    assert np.allclose(again.future(k, 10)[1], db.future(k, 10)[1], atol=5e-3)  # axes and velocities stored as float16
    (tmp_path / "db.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable clip database"):
        load_clipdb(tmp_path / "db.npz")


def test_clipdb_cli(library, tmp_path, capsys):
    from fightdemo.cli import main

    assert main(["data", "clipdb", "--clips", str(library), "--out", str(tmp_path / "c.npz")]) == 0
    assert "2 clips" in capsys.readouterr().out and len(load_clipdb(tmp_path / "c.npz").clips) == 2


def test_phase_delta_target_advances_into_each_sample():
    from fightdemo.control.locomotion_data import clip_phases
    from fightdemo.features import world_frames

    m = walk_motion(3.0)
    x, y = locomotion_pairs(m)
    _, delta = clip_phases(world_frames(m))
    i = 40
    assert np.allclose(LOCOMOTION_OUTPUT.get(y, "phase_delta")[i, 0], delta[i])  # phase of frame i -> i+1


def test_batched_springs_and_locomotion_output_equal_one_fighter_at_a_time():
    from fightdemo.character import initial_state
    from fightdemo.control.locomotion import (
        LocomotionState,
        apply_output,
        apply_outputs,
        spring_trajectories,
        spring_trajectory,
    )

    chars = [
        initial_state(root_pos=np.array([0.0, 0.0, 0.0])),
        initial_state(root_pos=np.array([1.0, 0.0, 2.0]), root_yaw=2.0),
    ]
    states = [LocomotionState(facing_goal=0.5, velocity=np.array([0.3, 0.0, 0.1])), LocomotionState(facing_goal=-1.0)]
    goals = [np.array([0.0, 0.0, 1.3]), np.array([-2.6, 0.0, 0.0])]
    roots, stepped = spring_trajectories(chars, states, goals)
    y = np.random.default_rng(0).standard_normal((2, LOCOMOTION_OUTPUT.size)) * 0.3
    both = apply_outputs(y, stepped, roots)
    for k in range(2):
        root, st = spring_trajectory(chars[k], states[k], goals[k])
        assert np.array_equal(root, roots[k]) and np.array_equal(st.velocity, stepped[k].velocity)
        assert st.facing_rate == stepped[k].facing_rate and np.array_equal(st.drive, stepped[k].drive)
        series, loco = apply_output(y[k], stepped[k], roots[k])
        assert np.array_equal(series.root, both[k][0].root) and np.array_equal(series.keys, both[k][0].keys)
        assert np.array_equal(loco.phase_history, both[k][1].phase_history)
    assert not np.array_equal(roots[0], roots[1])
