"""Root extraction, contacts, mirroring and the generator's features (DESIGN.md, "Skeleton and features").

Every vector is written through :mod:`fightdemo.layout`; world quantities are computed once per
clip and then gathered for all frames at once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from fightdemo import quat
from fightdemo.layout import (
    FPS,
    FUTURE_SAMPLES,
    FWD,
    GENERATOR_INPUT,
    GENERATOR_OUTPUT,
    POS,
    PRESENT,
    UP,
    VEL,
    WINDOW_SAMPLES,
    WINDOW_STEP,
)
from fightdemo.mocap.motion import Motion
from fightdemo.skeleton import CANONICAL, CONTACT_JOINTS, KEY_JOINTS, mirror_indices

KEY_INDEX = np.array([CANONICAL.index(n) for n in KEY_JOINTS])
CONTACT_INDEX = np.array([CANONICAL.index(n) for n in CONTACT_JOINTS])
OFFSETS = np.arange(-PRESENT, WINDOW_SAMPLES - PRESENT) * WINDOW_STEP  # -30 .. +30 frames
Z, Y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])

# Contact thresholds: a foot is planted when its toe or ankle is near the floor and slow.
# Standing still, the toe joint sits at 2.5 cm and the ankle at 8 cm; walking feet in
# stance move < 0.3 m/s, in swing > 1 m/s.
CONTACT_HEIGHT = {"Foot": (0.07, 0.13), "Hand": (0.10, 0.10)}
CONTACT_SPEED = 0.6


def smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 with edge padding."""
    if sigma <= 0 or len(x) < 2:
        return x
    r = int(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)])
    return (
        np.stack([np.convolve(pad[:, c], k, mode="valid") for c in range(x.shape[1])], axis=1)
        if x.ndim == 2
        else np.convolve(pad, k, "valid")
    )


def velocities(x: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Backward finite differences along time (the first frame copies the second)."""
    v = np.empty_like(x)
    v[1:] = (x[1:] - x[:-1]) * fps
    v[:1] = v[1:2] if len(x) > 1 else 0.0
    return v


@dataclass
class Root:
    """Ground-projected root per frame: position (T, 3) with y = 0 and heading rotation (T, 4)."""

    pos: np.ndarray
    rot: np.ndarray

    @cached_property
    def yaw(self) -> np.ndarray:
        """Unwrapped heading angles (T,), computed once (the rotations are not changed after construction)."""
        return np.unwrap(quat.yaw(self.rot))


def extract_root(gpos: np.ndarray, facing_sigma: float = 4.0, position_sigma: float = 1.0) -> Root:
    """Hips projected on the ground; facing from the hip and shoulder axes, smoothed over time."""
    idx = CANONICAL.index
    across = (gpos[:, idx("UpperLeg_L")] - gpos[:, idx("UpperLeg_R")]) + (
        gpos[:, idx("UpperArm_L")] - gpos[:, idx("UpperArm_R")]
    )
    fwd = np.cross(across, Y)
    fwd[:, 1] = 0.0
    fwd = smooth(fwd, facing_sigma)
    yaw = np.arctan2(fwd[:, 0], fwd[:, 2])
    pos = smooth(gpos[:, 0].copy(), position_sigma)
    pos[:, 1] = 0.0
    return Root(pos, quat.from_yaw(yaw))


def contacts(gpos: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Binary contacts (T, 4) for feet and hands in :data:`CONTACT_JOINTS` order."""
    speed = np.linalg.norm(velocities(gpos, fps), axis=-1)
    out = np.zeros((len(gpos), len(CONTACT_JOINTS)), dtype=bool)
    for k, name in enumerate(CONTACT_JOINTS):
        part, side = name.split("_")
        j = CANONICAL.index(name)
        if part == "Foot":
            t = CANONICAL.index(f"Toes_{side}")
            toe = (gpos[:, t, 1] < CONTACT_HEIGHT["Foot"][0]) & (speed[:, t] < CONTACT_SPEED)
            heel = (gpos[:, j, 1] < CONTACT_HEIGHT["Foot"][1]) & (speed[:, j] < CONTACT_SPEED)
            out[:, k] = toe | heel
        else:
            out[:, k] = (gpos[:, j, 1] < CONTACT_HEIGHT["Hand"][0]) & (speed[:, j] < CONTACT_SPEED)
    return out


_MIRROR = mirror_indices(CANONICAL.names)


def mirror(m: Motion) -> Motion:
    """Left/right swap: reflect across the YZ plane (x -> -x) and exchange left and right joints."""
    rot = m.rotations[:, _MIRROR] * np.array([1.0, 1.0, -1.0, -1.0])
    hips = m.hips * np.array([-1.0, 1.0, 1.0])
    return replace(
        m,
        rotations=rot,
        hips=hips,
        name=m.name + "_mirror",
        info={**m.info, "mirrored": not m.info.get("mirrored", False)},
    )


@dataclass
class Frames:
    """World-space per-frame quantities of a clip, the raw material of every feature."""

    root: Root
    pos: np.ndarray  # (T, J, 3)
    fwd: np.ndarray  # (T, J, 3)
    up: np.ndarray  # (T, J, 3)
    vel: np.ndarray  # (T, J, 3)
    root_vel: np.ndarray  # (T, 3)
    length: np.ndarray  # (T,) path length travelled since frame 0
    contacts: np.ndarray  # (T, 4)

    @property
    def frames(self) -> int:
        return len(self.pos)


def world_frames(m: Motion) -> Frames:
    grot, gpos = m.global_transforms()
    root = extract_root(gpos)
    root_vel = velocities(root.pos, m.fps)
    step = np.linalg.norm(np.diff(root.pos, axis=0), axis=-1)
    return Frames(
        root,
        gpos,
        quat.rotate(grot, Z),
        quat.rotate(grot, Y),
        velocities(gpos, m.fps),
        root_vel,
        np.concatenate([[0.0], np.cumsum(step)]),
        contacts(gpos, m.fps),
    )


def _to_root(
    rot_inv: np.ndarray, origin: np.ndarray, p: np.ndarray | None = None, d: np.ndarray | None = None
) -> np.ndarray:
    """Positions (p) or directions (d) into the root space given by (inverse rotation, origin)."""
    if p is not None:
        return quat.rotate(rot_inv, p - origin)
    return quat.rotate(rot_inv, d)


def control_series(
    f: Frames, at: np.ndarray, space: np.ndarray, key_index: np.ndarray = KEY_INDEX, offsets: np.ndarray = OFFSETS
) -> tuple[np.ndarray, np.ndarray]:
    """Control series sampled around frames ``at`` (N,) in the root spaces of frames ``space`` (N,).

    Returns the root channel (N, 13, 8) and key-joint channels (N, 13, 11, 12); samples past the
    clip's ends hold the first/last frame. ``key_index`` picks the key joints out of ``f``'s joints
    (all 21 by default; pass ``arange(11)`` for frames that hold only the key joints). ``offsets`` picks
    the sample frames relative to ``at`` (default: all 13; the future half alone is ``OFFSETS[PRESENT:]``).
    """
    s = np.clip(at[:, None] + offsets[None], 0, f.frames - 1)  # (N, samples)
    inv = quat.inv(f.root.rot[space])[:, None]  # (N, 1, 4)
    origin = f.root.pos[space][:, None]
    root = np.zeros(s.shape + (8,))
    root[..., 0:2] = _to_root(inv, origin, p=f.root.pos[s])[..., [0, 2]]
    root[..., 2:4] = _to_root(inv, None, d=quat.rotate(f.root.rot[s], Z))[..., [0, 2]]
    root[..., 4:6] = _to_root(inv, None, d=f.root_vel[s])[..., [0, 2]]
    root[..., 6] = f.length[s] - f.length[space][:, None]
    yaw = f.root.yaw
    root[..., 7] = yaw[s] - yaw[space][:, None]
    k = key_index
    inv4 = inv[:, :, None]
    keys = np.zeros(s.shape + (len(k), 12))
    keys[..., POS] = _to_root(inv4, origin[:, :, None], p=f.pos[s][:, :, k])
    keys[..., FWD] = _to_root(inv4, None, d=f.fwd[s][:, :, k])
    keys[..., UP] = _to_root(inv4, None, d=f.up[s][:, :, k])
    keys[..., VEL] = _to_root(inv4, None, d=f.vel[s][:, :, k])
    return root, keys


def pose(f: Frames, at: np.ndarray) -> np.ndarray:
    """Pose (N, 21, 12) of frames ``at`` in their own root spaces."""
    inv = quat.inv(f.root.rot[at])[:, None]
    out = np.zeros((len(at), f.pos.shape[1], 12))
    out[..., POS] = _to_root(inv, f.root.pos[at][:, None], p=f.pos[at])
    out[..., FWD] = _to_root(inv, None, d=f.fwd[at])
    out[..., UP] = _to_root(inv, None, d=f.up[at])
    out[..., VEL] = _to_root(inv, None, d=f.vel[at])
    return out


def gating(keys: np.ndarray) -> np.ndarray:
    """Velocity magnitudes (N, 7, 11) of the key joints over the future samples of a control series."""
    v = keys[..., PRESENT : PRESENT + FUTURE_SAMPLES, :, VEL]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    return np.sqrt(
        vx * vx + vy * vy + vz * vz
    )  # np.linalg.norm's arithmetic (left to right), without its wrapper or a reduction


def root_update(f: Frames, at: np.ndarray) -> np.ndarray:
    """(dx, dz, dyaw) from frame ``at`` to ``at + 1``, in the root space of ``at``."""
    nxt = np.minimum(at + 1, f.frames - 1)
    d = quat.rotate(quat.inv(f.root.rot[at]), f.root.pos[nxt] - f.root.pos[at])
    yaw = f.root.yaw
    return np.stack([d[:, 0], d[:, 2], yaw[nxt] - yaw[at]], axis=-1)


def generator_pairs(m: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Training pairs of a clip: X (T-1, input size) and Y (T-1, output size), float32.

    Row i: control series C_{i+1} and pose P_i, both in the root space of frame i, and the gating
    input; target: pose P_{i+1} in its own root space, contacts at i+1, root update i -> i+1.
    """
    f = world_frames(m)
    i = np.arange(f.frames - 1)
    root, keys = control_series(f, i + 1, i)
    x = GENERATOR_INPUT.empty((len(i),))
    GENERATOR_INPUT.set(x, "control_root", root)
    GENERATOR_INPUT.set(x, "control_keys", keys)
    GENERATOR_INPUT.set(x, "pose", pose(f, i))
    GENERATOR_INPUT.set(x, "gating", gating(keys))
    y = GENERATOR_OUTPUT.empty((len(i),))
    GENERATOR_OUTPUT.set(y, "pose", pose(f, i + 1))
    GENERATOR_OUTPUT.set(y, "contacts", f.contacts[i + 1].astype(np.float32))
    GENERATOR_OUTPUT.set(y, "root_update", root_update(f, i))
    return x, y
