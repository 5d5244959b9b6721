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

import functools
import math
from dataclasses import dataclass

import numpy as np

from fightdemo import kernels, quat
from fightdemo.control.attacks import Attack, Strike
from fightdemo.control.clipdb import ClipDB
from fightdemo.layering import Series
from fightdemo.layout import FPS, FUTURE_SAMPLES, FWD, GENERATOR_INPUT, POS, UP, VEL, WINDOW_STEP
from fightdemo.skeleton import CANONICAL, KEY_JOINTS

TURN_RATE = 5.0  # rad/s the lock-on facing may turn the series by
MAX_SWING = 0.9  # rad: largest yaw the redirect swings a strike by
MAX_REACH = 0.6  # metres: largest translation of the striking limb
OVERSHOOT = (
    0.25  # metres the limb is aimed past the target point (the generator follows a key joint's series short of it)
)
BODY_FOLLOW = {"Chest": 0.5, "Head": 0.5, "Hips": 0.3}  # share of the limb's shift the body leans in by
HOLD = 8  # frames the redirect stays fully on after the peak (the generator reaches the series' peak a few frames late)
SAMPLE_FRAMES = np.arange(FUTURE_SAMPLES) * WINDOW_STEP  # the future samples' frame offsets 0 .. 30
SAMPLE_TIMES = SAMPLE_FRAMES / FPS
_K = {n: i for i, n in enumerate(KEY_JOINTS)}
LIMB_CHAIN = {
    "Hand_L": ("Hand_L", "LowerArm_L"),
    "Hand_R": ("Hand_R", "LowerArm_R"),
    "Foot_L": ("Foot_L", "LowerLeg_L"),
    "Foot_R": ("Foot_R", "LowerLeg_R"),
}
TARGETS = ("Head", "Chest", "Hips")  # opponent joints a strike may aim at (the one nearest the clip's peak height)
_TARGET_JOINTS = np.array([CANONICAL.index(n) for n in TARGETS])
_TURN_LIMIT = TURN_RATE * SAMPLE_TIMES  # the largest turn at each sample
_KEY_X, _KEY_Z = slice(0, 12, 3), slice(2, 12, 3)  # x and z of a key sample's position, forward, up and velocity
assert (POS, FWD, UP, VEL) == (
    slice(0, 3),
    slice(3, 6),
    slice(6, 9),
    slice(9, 12),
)  # the four vectors _KEY_X/_KEY_Z step over
# a root sample's fields, in the order rotate_arrays unpacks them (x and z of position, direction, velocity; length;
# yaw)
assert GENERATOR_INPUT.part("control_root").fields == ("px", "pz", "dx", "dz", "vx", "vz", "length", "angle")
_KEY_FLAT = np.arange(FUTURE_SAMPLES * len(KEY_JOINTS) * 12).reshape(FUTURE_SAMPLES, len(KEY_JOINTS), 12)
_KEY_X_AT, _KEY_Z_AT = (
    _KEY_FLAT[..., _KEY_X].copy(),
    _KEY_FLAT[..., _KEY_Z].copy(),
)  # flat indices of the keys' x, z (7, 11, 4)
_SAMPLE_OF_KEY = np.broadcast_to(np.arange(FUTURE_SAMPLES)[:, None, None], _KEY_X_AT.shape).copy()  # each one's sample
_ROOT_COLUMN = {f: i for i, f in enumerate(GENERATOR_INPUT.part("control_root").fields)}
# what kernels.series.rotate_series turns: the root's x, z pairs and its yaw, a key sample's x, z pairs
_TURN_COLUMNS = (
    np.array([_ROOT_COLUMN[f] for f in ("px", "dx", "vx")]),
    np.array([_ROOT_COLUMN[f] for f in ("pz", "dz", "vz")]),
    _ROOT_COLUMN["angle"],
    np.arange(12)[_KEY_X].copy(),
    np.arange(12)[_KEY_Z].copy(),
)
# The key joints a redirect shifts, and by what share of the limb's shift: the limb, its forearm/shin by half, the body.
# As columns of a sample's flat keys (11 * 12,): each joint's x, y, z position; with each column's share and axis.
_FOLLOW_SHARES = (1.0, 0.5, *BODY_FOLLOW.values())
_FOLLOW = {
    limb: np.array([12 * _K[j] + k for j in (hand, fore, *BODY_FOLLOW) for k in range(3)])
    for limb, (hand, fore) in LIMB_CHAIN.items()
}
_FOLLOW_SHARE = np.repeat(_FOLLOW_SHARES, 3)
_FOLLOW_AXIS = np.tile(np.arange(3), len(_FOLLOW_SHARES))


def _rotate_y(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) about +Y by ``angle`` (broadcast over the leading axes)."""
    c, s = np.cos(angle), np.sin(angle)
    x, z = v[..., 0], v[..., 2]
    out = v.copy()
    out[..., 0], out[..., 2] = c * x + s * z, -s * x + c * z
    return out


def rotate_samples(series: Series, angle: np.ndarray, keys_only: bool = False) -> Series:
    """Each future sample j rotated about the current root's vertical axis by ``angle[j]`` (7,).

    One strided product rotates the x, z of all four vectors (position, forward, up, velocity) of every key joint,
    one more the root's position, direction and velocity."""
    return Series(*rotate_arrays(series.root, series.keys, angle, keys_only))


def rotate_arrays(
    root: np.ndarray, keys: np.ndarray, angle: np.ndarray, keys_only: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rotate_samples` of a series' arrays root (7, 8) and keys (7, 11, 12), float32 or float64 (e.g. a clip's
    read-only future): new float64 arrays, so a clip's series is converted and rotated in one copy.

    The turn runs compiled on the copies (:func:`fightdemo.kernels.series.rotate_series`), each sample's cosine and
    sine taken by numpy; :func:`rotate_arrays_numpy` is its reference."""
    a = np.array(angle, dtype=float)  # a copy: the kernel's one signature (a caller's view may be strided, read-only)
    out_root, out_keys = root.astype(float, order="C"), keys.astype(float, order="C")
    kernels.series.rotate_series(out_root, out_keys, np.cos(a), np.sin(a), a, keys_only, *_TURN_COLUMNS)
    return out_root, out_keys


def rotate_arrays_numpy(
    root: np.ndarray, keys: np.ndarray, angle: np.ndarray, keys_only: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rotate_arrays` in numpy and Python floats (the reference of the compiled turn).

    The keys' x, z and each sample's cos, sin are taken into contiguous arrays first; the root's seven samples are
    rotated on Python floats. ``c * z - s * x`` is ``-s * x + c * z`` to the bit (negation and subtraction are exact,
    addition commutes), so the results equal the strided formulation's."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    ck, sk = c.take(_SAMPLE_OF_KEY), s.take(_SAMPLE_OF_KEY)
    out_keys = keys.astype(float, order="C")
    x, z = out_keys.take(_KEY_X_AT), out_keys.take(_KEY_Z_AT)
    out_keys[..., _KEY_X] = ck * x + sk * z
    out_keys[..., _KEY_Z] = ck * z - sk * x
    if keys_only:
        return root.astype(float, order="C"), out_keys
    flat = []
    for cj, sj, aj, (px, pz, dx, dz, vx, vz, length, ang) in zip(
        c.tolist(), s.tolist(), a.tolist(), root.tolist(), strict=True
    ):
        flat += (
            cj * px + sj * pz,
            cj * pz - sj * px,
            cj * dx + sj * dz,
            cj * dz - sj * dx,
            cj * vx + sj * vz,
            cj * vz - sj * vx,
            length,
            ang + aj,
        )
    return np.array(flat).reshape(root.shape), out_keys


def bearing(root_pos: np.ndarray, root_yaw: float, point: np.ndarray) -> float:
    """Yaw (rad) to turn by so the root faces ``point`` (world), wrapped to [-pi, pi)."""
    dx, _, dz = (point - root_pos).tolist()
    return (float(np.arctan2(dx, dz)) - root_yaw + math.pi) % (2 * math.pi) - math.pi


def turn_angles(error: float) -> np.ndarray:
    """Per-sample yaw (7,) that turns by ``error`` at most at :data:`TURN_RATE` rad/s."""
    return _sign(error) * np.minimum(abs(error), _TURN_LIMIT)


def _sign(x: float) -> float:
    """``np.sign`` of one number as a Python float (+0.0 for either zero; nan stays nan)."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else float(x)


def to_local(root_pos: np.ndarray, root_yaw: float, p: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the root space (root_pos, root_yaw)."""
    v = p - root_pos
    if v.shape != (3,):
        return quat.rotate(quat.inv(quat.from_yaw(np.asarray(root_yaw, dtype=float))), v)
    # one point: the same quaternion arithmetic as quat.rotate(quat.inv(quat.from_yaw(yaw)), v), on Python floats
    vx, vy, vz = v.tolist()
    sn = math.sin(root_yaw / 2)
    w, ux, uy, uz = math.cos(root_yaw / 2), -(0.0 * sn), -sn, -(0.0 * sn)
    tx, ty, tz = 2.0 * (uy * vz - uz * vy), 2.0 * (uz * vx - ux * vz), 2.0 * (ux * vy - uy * vx)
    return np.array(
        [vx + w * tx + (uy * tz - uz * ty), vy + w * ty + (uz * tx - ux * tz), vz + w * tz + (ux * ty - uy * tx)]
    )


@dataclass(frozen=True)
class Aim:
    """Where a strike goes: its peak limb position and the target, both in the attacker's current root space."""

    limb: str
    peak: np.ndarray  # (3,) where the clip's limb peaks
    target: np.ndarray  # (3,)
    frames_to_peak: int
    swing: float  # rad, clamped
    shift: np.ndarray  # (3,) limb translation after the swing, clamped to MAX_REACH


def _peaks_at(db: ClipDB, strike: Strike, limb: str, frames: np.ndarray) -> np.ndarray:
    """The limb's position at the strike's peak in the root space of each of the strike's ``frames`` (N,) -> (N, 3)."""
    f = db.frames_of(strike.clip)
    now = np.minimum(strike.start + frames, f.frames - 1)
    return quat.rotate(quat.inv(f.root.rot[now]), f.pos[strike.peak, _K[limb]] - f.root.pos[now])


def _peak(db: ClipDB, attack: Attack, limb: str) -> tuple[np.ndarray, list[float], float]:
    """:func:`peak_in_root_space` (read-only), its coordinates and its heading (rad about +Y from +Z). Computed for all
    the strike's frames at once when it first plays, and kept (the clips do not change)."""
    s = attack.strike
    key = ("peaks", s.clip, s.start, s.peak, s.end, limb)
    if key not in db.memo:
        p = _peaks_at(db, s, limb, np.arange(max(s.end - s.start, 0) + 1))
        p.flags.writeable = False
        db.memo[key] = (p, p.tolist(), np.arctan2(p[:, 0], p[:, 2]).tolist())
    p, coords, heading = db.memo[key]
    if 0 <= attack.frame < len(p):
        return p[attack.frame], coords[attack.frame], heading[attack.frame]
    q = _peaks_at(db, s, limb, np.array([attack.frame]))[0]  # past the strike's end (it plays on while blending out)
    return q, q.tolist(), float(np.arctan2(q[0], q[2]))


def peak_in_root_space(db: ClipDB, attack: Attack, limb: str) -> np.ndarray:
    """The striking limb's position (read-only) at the strike's peak, in the root space of the strike's current
    frame."""
    return _peak(db, attack, limb)[0]


def striking_limb(db: ClipDB, attack: Attack) -> str:
    """The strike's limb; for a whole-body signature move, the hand or foot that reaches furthest at its peak."""
    if attack.strike.limb != "all":
        return attack.strike.limb
    key = ("limb", attack.strike.clip, attack.strike.peak)
    if key not in db.memo:
        f = db.frames_of(attack.strike.clip)
        p = attack.strike.peak
        cand = list(LIMB_CHAIN)
        reach = [np.linalg.norm((f.pos[p, _K[c]] - f.root.pos[p])[[0, 2]]) for c in cand]
        db.memo[key] = cand[int(np.argmax(reach))]
    return db.memo[key]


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
    peak, (px, py, pz), peak_heading = _peak(db, attack, limb)
    # on Python floats; norms as np.linalg.norm takes them (sqrt of the dot product), so the result is the same
    tx, ty, tz = np.asarray(target_local, dtype=float).tolist()
    flat = np.array([tx, 0.0, tz])
    n = max(math.sqrt(flat.dot(flat)), 1e-6)
    tx, tz = tx + tx / n * OVERSHOOT, tz + tz / n * OVERSHOOT  # aimed past the target, horizontally
    swing = (float(np.arctan2(tx, tz)) - peak_heading + math.pi) % (2 * math.pi) - math.pi
    swing = min(max(swing, -MAX_SWING), MAX_SWING)
    c, s = math.cos(swing), math.sin(swing)
    shift = np.array([tx - (c * px + s * pz), ty - py, tz - (-s * px + c * pz)])  # target minus the swung peak
    n = math.sqrt(shift.dot(shift))
    if n > MAX_REACH:
        shift = shift * (MAX_REACH / n)
    to_peak = attack.strike.peak - (attack.strike.start + attack.frame)
    return Aim(limb, peak, np.array([tx, ty, tz]), int(to_peak), swing, shift)


def strike_weights(attack: Attack) -> np.ndarray:
    """Blend weight (7,) of the redirect at each future sample: smooth 0 -> 1 over the wind-up, 1 for :data:`HOLD`
    frames,
    1 -> 0 over the rest of the recovery. Read-only (shared)."""
    s = attack.strike
    table = _strike_weights(s.start, s.peak, s.end)
    return (
        table[attack.frame]
        if 0 <= attack.frame < len(table)
        else _weights(s.start, s.peak, s.end, s.start + attack.frame)
    )


@functools.cache
def _strike_weights(start: int, peak: int, end: int) -> np.ndarray:
    """:func:`strike_weights` at every frame of a strike with this timing (frames, 7), computed once."""
    w = _weights(start, peak, end, np.arange(start, max(end, start) + 1)[:, None])
    w.flags.writeable = False
    return w


def _weights(start: int, peak: int, end: int, now: int | np.ndarray) -> np.ndarray:
    frames = now + 1 + SAMPLE_FRAMES
    up = np.clip((frames - start) / max(peak - start, 1), 0.0, 1.0)
    hold = peak + HOLD
    down = np.clip((end - frames) / max(end - hold, 1), 0.0, 1.0)
    w = np.where(frames <= peak, up, np.where(frames <= hold, 1.0, down))
    return w * w * (3 - 2 * w)


def redirect_attack(series: Series, attack: Attack, a: Aim) -> Series:
    """The strike's series swung by ``a.swing`` and its limb shifted by ``a.shift``, both weighted over the strike."""
    return redirect_arrays(series.root, series.keys, attack, a)


def redirect_arrays(root: np.ndarray, keys: np.ndarray, attack: Attack, a: Aim) -> Series:
    """:func:`redirect_attack` of a series' arrays (float32 or float64, e.g. the strike clip's read-only future)."""
    w = strike_weights(attack)
    root, keys = rotate_arrays(root, keys, w * a.swing, keys_only=True)
    # the limb's, forearm's/shin's and body joints' positions, each by its share of the shift; keys.reshape is a view
    # (rotate_arrays made it C-contiguous)
    # w: a copy (a strike's table row is read-only, a row past the table not: one compiled signature for both)
    kernels.series.shift_columns(
        keys.reshape(len(w), -1), w.copy(), _FOLLOW[a.limb], _FOLLOW_SHARE, a.shift[_FOLLOW_AXIS]
    )
    return Series(root, keys)


def redirect_arrays_numpy(root: np.ndarray, keys: np.ndarray, attack: Attack, a: Aim) -> Series:
    """:func:`redirect_arrays` in numpy (the reference of the compiled shift)."""
    w = strike_weights(attack)
    root, keys = rotate_arrays_numpy(root, keys, w * a.swing, keys_only=True)
    flat = keys.reshape(len(w), -1)
    flat[:, _FOLLOW[a.limb]] += (w[:, None] * _FOLLOW_SHARE) * a.shift[_FOLLOW_AXIS]
    return Series(root, keys)


def target_point(
    opponent_positions: np.ndarray, opponent_velocity: np.ndarray, frames_ahead: int, peak_height: float
) -> np.ndarray:
    """World target: the opponent's head, chest or hips (the one nearest the strike's peak height), led by its
    velocity."""
    heights = opponent_positions[_TARGET_JOINTS, 1].tolist()
    nearest = min(range(len(TARGETS)), key=lambda i: abs(heights[i] - peak_height))  # the first of equals, as argmin
    ahead = max(frames_ahead, 0)
    return np.array(
        [
            p + v * ahead / FPS
            for p, v in zip(
                opponent_positions[_TARGET_JOINTS[nearest]].tolist(), opponent_velocity.tolist(), strict=True
            )
        ]
    )
