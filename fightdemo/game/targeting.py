"""Targeting (paper section 5, A.4), analytic: turn towards the opponent and redirect a strike's series onto it.

Two pieces, both applied to control series in the fighter's root space:

- :func:`rotate_samples` with :func:`turn_angles` rotates every future sample about the vertical axis by an angle
  that ramps towards the bearing of the opponent at a limited turn rate (lock-on facing of the idle series).
- :func:`redirect_attack` moves the strike so its peak lands on the opponent's target joint: the series is
  expressed relative to the opponent (T_B^A: where the target is in the attacker's space at the strike's peak,
  from the opponent's root and its velocity), and the difference between where the clip's limb peaks and that
  target is blended in over the wind-up and out over the recovery: a yaw about the root (the whole strike
  swings round) plus a bounded translation of the striking limb (the forearm/shin follows by half).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo import quat
from fightdemo.control.attacks import Attack, Strike
from fightdemo.control.clipdb import ClipDB
from fightdemo.layering import Series
from fightdemo.layout import FPS, FUTURE_SAMPLES, FWD, POS, UP, VEL, WINDOW_STEP
from fightdemo.skeleton import CANONICAL, KEY_JOINTS

TURN_RATE = 5.0  # rad/s the lock-on facing may turn the series by
MAX_SWING = 0.9  # rad: largest yaw the redirect swings a strike by
MAX_REACH = 0.6  # metres: largest translation of the striking limb
OVERSHOOT = 0.25  # metres the limb is aimed past the target point (the generator follows a key joint's series short of it)
BODY_FOLLOW = {"Chest": 0.5, "Head": 0.5, "Hips": 0.3}  # share of the limb's shift the body leans in by
HOLD = 8  # frames the redirect stays fully on after the peak (the generator reaches the series' peak a few frames late)
SAMPLE_FRAMES = np.arange(FUTURE_SAMPLES) * WINDOW_STEP  # the future samples' frame offsets 0 .. 30
SAMPLE_TIMES = SAMPLE_FRAMES / FPS
_K = {n: i for i, n in enumerate(KEY_JOINTS)}
LIMB_CHAIN = {"Hand_L": ("Hand_L", "LowerArm_L"), "Hand_R": ("Hand_R", "LowerArm_R"),
              "Foot_L": ("Foot_L", "LowerLeg_L"), "Foot_R": ("Foot_R", "LowerLeg_R")}
TARGETS = ("Head", "Chest", "Hips")  # opponent joints a strike may aim at (the one nearest the clip's peak height)


def wrap(a: float | np.ndarray) -> float | np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _rotate_y(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) about +Y by ``angle`` (broadcast over the leading axes)."""
    c, s = np.cos(angle), np.sin(angle)
    x, z = v[..., 0], v[..., 2]
    out = v.copy()
    out[..., 0], out[..., 2] = c * x + s * z, -s * x + c * z
    return out


def rotate_samples(series: Series, angle: np.ndarray, keys_only: bool = False) -> Series:
    """Each future sample j rotated about the current root's vertical axis by ``angle[j]`` (7,)."""
    a = np.asarray(angle, dtype=float)
    keys = series.keys.copy()
    ak = a[:, None]
    for sl in (POS, FWD, UP, VEL):
        keys[..., sl] = _rotate_y(keys[..., sl], ak)
    root = series.root.copy()
    if not keys_only:
        c, s = np.cos(a), np.sin(a)
        for i in (0, 2, 4):  # (px, pz), (dx, dz), (vx, vz)
            x, z = root[:, i].copy(), root[:, i + 1].copy()
            root[:, i], root[:, i + 1] = c * x + s * z, -s * x + c * z
        root[:, 7] += a
    return Series(root, keys)


def bearing(root_pos: np.ndarray, root_yaw: float, point: np.ndarray) -> float:
    """Yaw (rad) to turn by so the root faces ``point`` (world), wrapped to [-pi, pi)."""
    d = point - root_pos
    return float(wrap(np.arctan2(d[0], d[2]) - root_yaw))


def turn_angles(error: float, rate: float = TURN_RATE) -> np.ndarray:
    """Per-sample yaw (7,) that turns by ``error`` at most at ``rate`` rad/s."""
    return np.sign(error) * np.minimum(abs(error), rate * SAMPLE_TIMES)


def to_local(root_pos: np.ndarray, root_yaw: float, p: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the root space (root_pos, root_yaw)."""
    return quat.rotate(quat.inv(quat.from_yaw(np.asarray(root_yaw, dtype=float))), p - root_pos)


@dataclass(frozen=True)
class Aim:
    """Where a strike goes: its peak limb position and the target, both in the attacker's current root space."""

    limb: str
    peak: np.ndarray  # (3,) where the clip's limb peaks
    target: np.ndarray  # (3,)
    frames_to_peak: int
    swing: float  # rad, clamped
    shift: np.ndarray  # (3,) limb translation after the swing, clamped to MAX_REACH


def peak_in_root_space(db: ClipDB, attack: Attack, limb: str) -> np.ndarray:
    """The striking limb's position at the strike's peak, in the root space of the strike's current frame."""
    f = db.frames_of(attack.strike.clip)
    now = min(attack.strike.start + attack.frame, f.frames - 1)
    j = _K[limb]
    inv = quat.inv(f.root.rot[now])
    return quat.rotate(inv, f.pos[attack.strike.peak, j] - f.root.pos[now])


def striking_limb(db: ClipDB, attack: Attack) -> str:
    """The strike's limb; for a whole-body signature move, the hand or foot that reaches furthest at its peak."""
    if attack.strike.limb != "all":
        return attack.strike.limb
    f = db.frames_of(attack.strike.clip)
    p = attack.strike.peak
    cand = list(LIMB_CHAIN)
    reach = [np.linalg.norm((f.pos[p, _K[c]] - f.root.pos[p])[[0, 2]]) for c in cand]
    return cand[int(np.argmax(reach))]


def strikes_at_an_opponent(db: ClipDB, strikes: list[Strike]) -> list[Strike]:
    """The strikes that go at someone in front: the limb peaks ahead of the root (punches: hand at least 0.35 m ahead,
    0.9-1.9 m high; kicks: foot at least 0.25 m ahead and 0.45 m high). Steps in sword combos that the speed detector
    took for kicks drop out. Kinds left with none keep all theirs; signature moves are kept."""
    keep = []
    for s in strikes:
        if s.kind == "signature":
            keep.append(s)
            continue
        p = peak_in_root_space(db, Attack(s, 0), s.limb)
        ok = p[2] >= 0.35 and 0.9 <= p[1] <= 1.9 if s.kind == "punch" else p[2] >= 0.25 and p[1] >= 0.45
        if ok:
            keep.append(s)
    kinds = {s.kind for s in strikes}
    return keep + [s for s in strikes if s.kind in kinds - {k.kind for k in keep}]


def aim(db: ClipDB, attack: Attack, limb: str, target_local: np.ndarray) -> Aim:
    """Swing and shift that bring the clip's peak onto ``target_local`` (root space), each bounded."""
    peak = peak_in_root_space(db, attack, limb)
    flat = np.array([target_local[0], 0.0, target_local[2]])
    target_local = target_local + flat / max(float(np.linalg.norm(flat)), 1e-6) * OVERSHOOT
    swing = float(np.clip(wrap(np.arctan2(target_local[0], target_local[2]) - np.arctan2(peak[0], peak[2])), -MAX_SWING, MAX_SWING))
    shift = target_local - _rotate_y(peak, np.array(swing))
    n = float(np.linalg.norm(shift))
    if n > MAX_REACH:
        shift = shift * (MAX_REACH / n)
    to_peak = attack.strike.peak - (attack.strike.start + attack.frame)
    return Aim(limb, peak, np.asarray(target_local, dtype=float), int(to_peak), swing, shift)


def strike_weights(attack: Attack) -> np.ndarray:
    """Blend weight (7,) of the redirect at each future sample: smooth 0 -> 1 over the wind-up, 1 for :data:`HOLD` frames,
    1 -> 0 over the rest of the recovery."""
    s = attack.strike
    frames = s.start + attack.frame + 1 + SAMPLE_FRAMES
    up = np.clip((frames - s.start) / max(s.peak - s.start, 1), 0.0, 1.0)
    hold = s.peak + HOLD
    down = np.clip((s.end - frames) / max(s.end - hold, 1), 0.0, 1.0)
    w = np.where(frames <= s.peak, up, np.where(frames <= hold, 1.0, down))
    return w * w * (3 - 2 * w)


def redirect_attack(series: Series, attack: Attack, a: Aim) -> Series:
    """The strike's series swung by ``a.swing`` and its limb shifted by ``a.shift``, both weighted over the strike."""
    w = strike_weights(attack)
    out = rotate_samples(series, w * a.swing, keys_only=True)
    hand, fore = LIMB_CHAIN[a.limb]
    out.keys[:, _K[hand], POS] += w[:, None] * a.shift
    out.keys[:, _K[fore], POS] += 0.5 * w[:, None] * a.shift
    for joint, share in BODY_FOLLOW.items():
        out.keys[:, _K[joint], POS] += share * w[:, None] * a.shift
    return out


def target_point(opponent_positions: np.ndarray, opponent_velocity: np.ndarray, frames_ahead: int, peak_height: float) -> np.ndarray:
    """World target: the opponent's head, chest or hips (the one nearest the strike's peak height), led by its velocity."""
    joints = np.array([CANONICAL.index(n) for n in TARGETS])
    heights = opponent_positions[joints, 1]
    p = opponent_positions[joints[int(np.argmin(np.abs(heights - peak_height)))]]
    return p + opponent_velocity * max(frames_ahead, 0) / FPS
