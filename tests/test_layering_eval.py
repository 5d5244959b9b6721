import numpy as np

from fightdemo.evals.layering import ARMS, PAIRS, _joints, foot_skating, jitter, naive, penetration
from fightdemo.skeleton import CANONICAL
from tests.synthetic import punch_motion, walk_motion


def _standing(frames: int = 60) -> np.ndarray:
    _, pos = punch_motion("L", seconds=(frames - 1) / 30).global_transforms()
    return pos + np.array([0.0, 0.01, 0.0])  # toes 3.2 cm up, just above their flat-foot height


def test_skating_counts_planted_sliding_only():
    pos = _standing()
    assert foot_skating(pos) < 1e-6  # planted and still
    slide = pos.copy()
    slide[:, :, 0] += np.arange(len(pos))[:, None] * 0.01  # the whole body slides 1 cm per frame (30 cm/s)
    assert abs(foot_skating(slide) - 2 * 30.0 * (len(pos) - 1) / len(pos)) < 1.0  # both feet
    lifted = slide.copy()
    lifted[:, :, 1] += 0.5  # in the air: moving feet are not skating
    assert foot_skating(lifted) < 1e-6


def test_penetration_and_jitter():
    pos = _standing()
    assert penetration(pos) < 1e-6
    sunk = pos.copy()
    sunk[:, :, 1] -= 0.05
    assert abs(penetration(sunk) - 4.3) < 0.1  # 3.2 cm - 5 cm = 1.8 cm below the floor, 4.3 cm below 2.5 cm
    noisy = pos + np.random.default_rng(0).normal(0, 0.005, pos.shape)
    assert jitter(noisy) > 20 * max(jitter(pos), 1e-3)


def test_naive_layering_takes_the_donor_limb_rotations():
    base, donor = walk_motion(2.0), punch_motion("R", seconds=2.0)
    pos = naive(base, donor, ARMS, np.zeros(3), 40)
    _, bpos = base.global_transforms()
    legs = [CANONICAL.index(n) for n in ("Foot_L", "Foot_R", "Toes_L")]
    assert np.allclose(pos[:, legs], bpos[:40, legs])  # legs and root from the base
    hand = CANONICAL.index("Hand_R")
    assert np.abs(pos[:, hand] - bpos[:40, hand]).max() > 0.2  # the arm follows the punch
    assert set(_joints(ARMS)) == {CANONICAL.index(f"{n}_{s}") for n in ARMS for s in "LR"}
    assert len(PAIRS) == 4
