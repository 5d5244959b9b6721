"""From the generator's output to a clean character pose (DESIGN.md, runtime loop step 7).

:func:`update` applies the root update, rebuilds the pose by FK from the predicted rotations (bone
lengths exact) swung towards the predicted positions, locks feet in contact with two-bone IK, and
clamps feet above the floor. The state is explicit: a :class:`CharacterState` in, a new one out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fightdemo import ik, kernels, quat, rotmat
from fightdemo.features import KEY_INDEX, gating
from fightdemo.layering import Series, history_in_root_space
from fightdemo.layout import (
    FPS,
    FWD,
    GENERATOR_INPUT,
    GENERATOR_OUTPUT,
    POS,
    PRESENT,
    ROOT_FIELDS,
    UP,
    VEL,
    WINDOW_STEP,
)
from fightdemo.mocap.bvh import Bvh, from_transforms
from fightdemo.skeleton import CANONICAL, END_OFFSETS, TOE_HEIGHT, hip_height, local_from_global

PARENTS = CANONICAL.parents
OFFSETS = CANONICAL.offsets
Z, Y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
SIDES = ("L", "R")
UPPER = np.array([CANONICAL.index(f"UpperLeg_{s}") for s in SIDES])
LOWER = np.array([CANONICAL.index(f"LowerLeg_{s}") for s in SIDES])
FOOT = np.array([CANONICAL.index(f"Foot_{s}") for s in SIDES])
TOES = np.array([CANONICAL.index(f"Toes_{s}") for s in SIDES])
ANKLE_HEIGHT = TOE_HEIGHT - float(OFFSETS[TOES[0], 1])  # 8 cm: ankle above the floor when the foot is flat
_CONTACT_FIELDS = GENERATOR_OUTPUT.part("contacts").fields
FOOT_CONTACTS = np.array([_CONTACT_FIELDS.index(f"Foot_{s}") for s in SIDES])
_RU = GENERATOR_OUTPUT.part("root_update").fields
DX, DZ, DYAW = _RU.index("dx"), _RU.index("dz"), _RU.index("dyaw")
# Frames i-30 .. i: the past samples of C_{i+1} (the generator's) are i-29, i-24, .., i-4; those of the
# series around i (the locomotion module's) are i-30, i-25, .., i-5.
HISTORY_FRAMES = PRESENT * WINDOW_STEP + 1
N_JOINTS = len(PARENTS)
PARENTS_ARR = np.asarray(PARENTS)
_LEVELS = ik.levels(PARENTS)
SWUNG = np.array(
    [j for j in range(N_JOINTS) if ik.only_child(PARENTS)[j] >= 0]
)  # single-child joints: the bone has one direction
SWUNG_CHILD = ik.only_child(PARENTS)[SWUNG]
assert np.array_equal(SWUNG_CHILD, SWUNG + 1)
_ANCESTRY = np.zeros(
    (N_JOINTS, N_JOINTS - 1)
)  # [j, b - 1] = 1 where bone b (joint b and its parent) lies on the chain to joint j
for _j in range(1, N_JOINTS):
    _b = _j
    while _b > 0:
        _ANCESTRY[_j, _b - 1] = 1.0
        _b = PARENTS[_b]
_POSE, _CONTACTS, _ROOT_UPDATE = (GENERATOR_OUTPUT.part(n).slice for n in ("pose", "contacts", "root_update"))
PAST_SAMPLES = np.arange(PRESENT) * WINDOW_STEP + 1
_PAST = slice(1, PRESENT * WINDOW_STEP + 1, WINDOW_STEP)  # PAST_SAMPLES as a slice: history rows gathered as views
# The legs are joints 13..20 as (side L/R, bone upper/lower/foot/toes): one view of both legs' chains.
LEGS = slice(int(UPPER[0]), int(TOES[-1]) + 1)
assert np.array_equal(np.stack([UPPER, LOWER, FOOT, TOES], axis=1).ravel(), np.arange(LEGS.start, LEGS.stop))
_FEET = slice(int(FOOT[0]), int(FOOT[-1]) + 1, int(FOOT[1] - FOOT[0]))  # FOOT as a slice: views, not copies
assert np.array_equal(FOOT_CONTACTS, np.arange(FOOT_CONTACTS[0], FOOT_CONTACTS[-1] + 1))
_FOOT_CONTACT_COLUMNS = slice(_CONTACTS.start + int(FOOT_CONTACTS[0]), _CONTACTS.start + int(FOOT_CONTACTS[-1]) + 1)
_SWUNG_OFFSETS, _TOE_OFFSETS = OFFSETS[SWUNG_CHILD], OFFSETS[TOES]
_BONE_PARENTS, _BONE_OFFSETS = PARENTS_ARR[1:], OFFSETS[1:]
_INPUT_SLICES = {n: GENERATOR_INPUT.part(n).slice for n in ("control_root", "control_keys", "pose", "gating")}


@dataclass
class FootLock:
    """Per foot (L, R): world position it is held at, hold weight (1 held .. 0 free), held now, last predicted
    contact."""

    target: np.ndarray  # (2, 3)
    weight: np.ndarray  # (2,)
    locked: np.ndarray  # (2,) bool
    contact: np.ndarray  # (2,) bool
    rotation: np.ndarray = field(
        default_factory=lambda: np.broadcast_to(np.eye(3), (2, 3, 3)).copy()
    )  # (2, 3, 3) held foot rotations


@dataclass
class History:
    """World-space samples of the last :data:`HISTORY_FRAMES` frames, oldest first, newest (the current frame) last."""

    root_pos: np.ndarray  # (H, 3)
    root_yaw: np.ndarray  # (H,) unwrapped radians
    root_vel: np.ndarray  # (H, 3)
    length: np.ndarray  # (H,) path length travelled
    keys: np.ndarray  # (H, 11, 12) world POS / FWD / UP / VEL of the key joints
    _ring: tuple | None = field(
        default=None, init=False, repr=False, compare=False
    )  # (ring, the views above) after a push

    def push(
        self, root_pos: np.ndarray, root_yaw: float, root_vel: np.ndarray, length: float, keys: np.ndarray
    ) -> History:
        """The history one frame on: the oldest sample dropped, the given one appended.

        The new arrays are views of a :class:`_Ring` shared along a run: one row written, nothing copied, except
        when the ring is full or this history was pushed before (a branch) or its arrays were replaced.
        """
        r, n = self._ring, len(self.root_yaw)
        if (
            r is not None
            and r[1][0] is self.root_pos
            and r[1][1] is self.root_yaw
            and r[1][2] is self.root_vel
            and r[1][3] is self.length
            and r[1][4] is self.keys
            and r[0].end < len(r[0].root_yaw)
        ):
            ring = r[0]
            end = ring.end
            if end - n != r[2]:  # pushed before: these rows have a successor already
                ring = _Ring(self, n)
                end = n - 1
        else:
            ring, end = _Ring(self, n), n - 1
        ring.root_pos[end], ring.root_yaw[end], ring.root_vel[end], ring.length[end], ring.keys[end] = (
            root_pos,
            root_yaw,
            root_vel,
            length,
            keys,
        )
        ring.end = end + 1
        start = end + 1 - n
        views = (
            ring.root_pos[start : end + 1],
            ring.root_yaw[start : end + 1],
            ring.root_vel[start : end + 1],
            ring.length[start : end + 1],
            ring.keys[start : end + 1],
        )
        for v in views:  # consecutive histories share rows: a write through one would change the others
            v.flags.writeable = False
        out = History(*views)
        out._ring = (ring, (out.root_pos, out.root_yaw, out.root_vel, out.length, out.keys), start)
        return out


class _Ring:
    """Backing rows of successive histories, written once each: :meth:`History.push` slides a window along them."""

    ROWS = 4  # windows of rows held: one copy every (ROWS - 1) * H frames

    def __init__(self, h: History, n: int) -> None:
        """A ring holding ``h`` less its oldest sample (rows 0 .. n - 2); ``end`` is the next row to write."""
        size = n * self.ROWS
        self.root_pos, self.root_yaw, self.root_vel = np.empty((size, 3)), np.empty(size), np.empty((size, 3))
        self.length, self.keys = np.empty(size), np.empty((size,) + h.keys.shape[1:])
        self.root_pos[: n - 1], self.root_yaw[: n - 1], self.root_vel[: n - 1] = (
            h.root_pos[1:],
            h.root_yaw[1:],
            h.root_vel[1:],
        )
        self.length[: n - 1], self.keys[: n - 1] = h.length[1:], h.keys[1:]
        self.end = n - 1


@dataclass
class CharacterState:
    root_pos: np.ndarray  # (3,) y = 0
    root_yaw: float  # unwrapped radians, 0 facing +Z
    rotations: np.ndarray  # (21, 4) global, world space
    positions: np.ndarray  # (21, 3) world space
    pose: np.ndarray  # (21, 12) generator-space pose vector fed back as P_i
    feet: FootLock
    history: History
    frame: int = 0


# ---------------------------------------------------------------------------------------------- helpers


def _heading(yaw: float) -> np.ndarray:
    return quat.from_yaw(np.asarray(yaw, dtype=float))


def world_keys(rotations: np.ndarray, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Key-joint samples (11, 12) in world space: position, forward (+Z) and up (+Y) axes, velocity."""
    q = rotations[KEY_INDEX]
    k = np.empty((len(KEY_INDEX), 12))
    k[:, POS], k[:, FWD], k[:, UP], k[:, VEL] = (
        positions[KEY_INDEX],
        ik.rotate(q, Z),
        ik.rotate(q, Y),
        velocities[KEY_INDEX],
    )
    return k


def pose_vector(
    rotations: np.ndarray, positions: np.ndarray, velocities: np.ndarray, root_pos: np.ndarray, root_yaw: float
) -> np.ndarray:
    """The generator's pose vector (21, 12) of a world-space pose, in the root space (root_pos, root_yaw)."""
    inv = quat.inv(_heading(root_yaw))
    out = np.empty((len(rotations), 12))
    out[:, POS] = ik.rotate(inv, positions - root_pos)
    out[:, FWD] = ik.rotate(inv, ik.rotate(rotations, Z))
    out[:, UP] = ik.rotate(inv, ik.rotate(rotations, Y))
    out[:, VEL] = ik.rotate(inv, velocities)
    return out


def pose_from_vector(
    pose: np.ndarray, root_pos: np.ndarray, root_yaw: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World-space global rotations (Gram-Schmidt of the forward/up axes), positions and velocities, plus the
    heading."""
    heading = _heading(root_yaw)
    pos = ik.rotate(heading, pose[:, POS]) + root_pos
    rot = quat.from_frame(ik.rotate(heading, pose[:, FWD]), ik.rotate(heading, pose[:, UP]), Z, Y)
    return rot, pos, ik.rotate(heading, pose[:, VEL]), heading


SWING_CLEARANCE = 0.06  # m the ankle rises above its standing height when a free foot sweeps at SWING_SPEED or faster
SWING_SPEED = 2.0  # m/s


def _advance_lock(
    free: list[float],
    target: list[float],
    weight: float,
    locked: bool,
    contact: bool,
    enabled: bool,
    drift: float,
    release_step: float,
) -> tuple[list[float], float, bool]:
    """One foot's lock advanced one frame, in plain floats: the new (target, weight, locked).

    A contact onset holds the foot where it is shown now (``free`` blended towards ``target`` by ``weight``);
    the hold ends when the contact ends or the free foot drifts more than ``drift`` from it, then fades by
    ``release_step`` per frame; a foot still in contact when the fade is over is held again where it stands
    (a planted foot that shifted). Disabled: nothing held.
    """
    if not enabled:
        return target, 0.0, False
    onset = contact and not locked and weight <= 0.0
    if onset:
        target = [f + weight * (t - f) for f, t in zip(free, target, strict=True)]
    dx, dy, dz = free[0] - target[0], free[1] - target[1], free[2] - target[2]
    now = (locked or onset) and contact and not math.sqrt(dx * dx + dy * dy + dz * dz) > drift
    return target, 1.0 if now else max(0.0, weight - release_step), now


def _swing_lift(vx: float, vz: float, mx: float, mz: float, weight: float) -> float:
    """How far (m) a free foot is raised with its horizontal speed (the larger of velocity (vx, vz) and move (mx, mz)
    per axis).

    The generator's swing feet sometimes skim the floor; lifting the ankle and toes by up to
    :data:`SWING_CLEARANCE` in proportion to the speed (none for a held foot) keeps a moving foot off the
    ground without touching a planted one.
    """
    vx, vz = max(abs(vx), abs(mx)), max(abs(vz), abs(mz))
    return SWING_CLEARANCE * min(max(math.sqrt(vx * vx + vz * vz) / SWING_SPEED, 0.0), 1.0) * (1.0 - weight)


def _feet_step(
    states: Sequence[CharacterState],
    m: np.ndarray,
    free: np.ndarray,
    velocity: np.ndarray,
    contact: np.ndarray,
    dt: float,
    enabled: bool,
    drift: float,
    release_step: float,
) -> tuple[list[FootLock], list[list[float]], list[float]]:
    """The foot locks of every character advanced one frame: the new locks, IK targets (B * 2 lists of 3) and swing
    lifts (B * 2). The reference of the compiled :func:`feet_step`, which the step runs.

    ``m`` (B, 21, 3, 3) is updated in place: a locked foot keeps the rotation captured at its lock's onset,
    blended out with the lock's weight (a locked foot that kept turning with the network's prediction would
    swing its toes across the floor). ``free`` (B, 2, 3) are the feet before IK, ``velocity`` (B, 2, 3) their
    predicted velocities, ``contact`` (B, 2) the predicted contacts. Two feet per character: plain Python floats
    (the same IEEE arithmetic as numpy's elementwise operations). A lock's arrays that did not change are
    shared with the previous state (none of them is ever modified in place).
    """
    free_l, vel_l, contact_l = free.tolist(), velocity.tolist(), contact.tolist()
    locks, targets, lifts, held = (
        [],
        [],
        [],
        [],
    )  # held: (character, side, rotation, weight) of every foot with weight > 0
    fading = False
    for k, s in enumerate(states):
        old = s.feet
        old_target, old_weight, old_locked, shown = (
            old.target.tolist(),
            old.weight.tolist(),
            old.locked.tolist(),
            s.positions[_FEET].tolist(),
        )
        new_target, new_weight, new_locked, rotation = [], [], [], old.rotation
        for j in range(2):
            f = free_l[k][j]
            t, w, now = _advance_lock(
                f, old_target[j], old_weight[j], old_locked[j], contact_l[k][j], enabled, drift, release_step
            )
            goal = [f[0] + w * (t[0] - f[0]), f[1] + w * (t[1] - f[1]), f[2] + w * (t[2] - f[2])]
            if now and not old_locked[j]:  # a new hold: capture the foot's rotation
                if rotation is old.rotation:
                    rotation = old.rotation.copy()
                rotation[j] = m[k, FOOT[j]]
            if w > 0.0:
                held.append((k, j, rotation[j], w))
                fading = fading or w != 1.0
            p = shown[j]
            v = vel_l[k][j]
            lifts.append(_swing_lift(v[0], v[2], (goal[0] - p[0]) / dt, (goal[2] - p[2]) / dt, w))
            new_target.append(t)
            new_weight.append(w)
            new_locked.append(now)
            targets.append(goal)
        same_target = (
            new_target[0] is old_target[0] and new_target[1] is old_target[1]
        )  # no new hold: the old targets as they were
        locks.append(
            FootLock(
                old.target if same_target else np.array(new_target),
                old.weight if new_weight == old_weight and old.weight.dtype == np.float64 else np.array(new_weight),
                old.locked if new_locked == old_locked and old.locked.dtype == bool else np.array(new_locked),
                contact[k],
                rotation,
            )
        )
    for k, j, r, w in held:
        if not fading:  # no hold fading in or out: held or free as they are
            m[k, FOOT[j]] = r
        else:  # every held foot's up and forward axes blended with the prediction
            r, mf, v = r.tolist(), m[k, FOOT[j]].tolist(), 1 - w
            up = [w * r[i][1] + v * mf[i][1] for i in range(3)]
            fwd = [w * r[i][2] + v * mf[i][2] for i in range(3)]
            m[k, FOOT[j]] = rotmat.axes_matrix_floats(fwd, up)
    return locks, targets, lifts


def feet_step(
    states: Sequence[CharacterState],
    m: np.ndarray,
    free: np.ndarray,
    velocity: np.ndarray,
    contact: np.ndarray,
    dt: float,
    enabled: bool,
    drift: float,
    release_step: float,
) -> tuple[list[FootLock], np.ndarray, np.ndarray]:
    """:func:`_feet_step` compiled for all characters at once (:func:`fightdemo.kernels.character.feet_step`, the same
    arithmetic): the new locks (views of one array per field), the IK targets (B, 2, 3) and the swing lifts (B, 2)."""
    b = len(states)
    locks = [s.feet for s in states]
    new_target, new_weight = np.empty((b, 2, 3)), np.empty((b, 2))
    new_locked, new_rotation = np.empty((b, 2), bool), np.empty((b, 2, 3, 3))
    goals, lifts = np.empty((b, 2, 3)), np.empty((b, 2))
    kernels.character.feet_step(
        m,
        np.ascontiguousarray(free),
        np.ascontiguousarray(velocity),
        contact,
        np.ascontiguousarray(batch([s.positions[_FEET] for s in states])),  # one fighter's is a strided view
        batch([f.target for f in locks]).astype(float, copy=False),
        batch([f.weight for f in locks]).astype(float, copy=False),
        batch([f.locked for f in locks]).astype(bool, copy=False),
        batch([f.rotation for f in locks]).astype(float, copy=False),
        FOOT,
        bool(enabled),
        float(drift),
        float(release_step),
        float(dt),
        SWING_CLEARANCE,
        SWING_SPEED,
        new_target,
        new_weight,
        new_locked,
        new_rotation,
        goals,
        lifts,
    )
    return (
        [FootLock(new_target[k], new_weight[k], new_locked[k], contact[k], new_rotation[k]) for k in range(b)],
        goals,
        lifts,
    )


# ---------------------------------------------------------------------------------------------- state


def _state(
    rotations: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    root_pos: np.ndarray,
    root_yaw: float,
    pose: np.ndarray | None,
) -> CharacterState:
    keys = world_keys(rotations, positions, velocities)
    h = HISTORY_FRAMES
    history = History(
        np.tile(root_pos, (h, 1)), np.full(h, float(root_yaw)), np.zeros((h, 3)), np.zeros(h), np.tile(keys, (h, 1, 1))
    )
    feet = FootLock(positions[FOOT].copy(), np.zeros(2), np.zeros(2, bool), np.zeros(2, bool))
    if pose is None:
        pose = pose_vector(rotations, positions, velocities, root_pos, root_yaw)
    return CharacterState(
        np.array(root_pos, dtype=float),
        float(root_yaw),
        rotations,
        positions,
        np.array(pose, dtype=float),
        feet,
        history,
    )


def initial_state(
    pose: np.ndarray | None = None, root_pos: np.ndarray | None = None, root_yaw: float = 0.0
) -> CharacterState:
    """A standing character: the rest pose with the toes on the floor, or a dataset pose vector (21, 12) in root space.

    A pose vector is rebuilt by FK from its rotations (exact bone lengths) and fed back as given.
    """
    root_pos = np.zeros(3) if root_pos is None else np.array(root_pos, dtype=float)
    root_pos[1] = 0.0
    n = len(PARENTS)
    if pose is None:
        rot = np.broadcast_to(_heading(root_yaw), (n, 4)).copy()
        pos = ik.fk_global(PARENTS, OFFSETS, rot, root_pos + np.array([0.0, hip_height(), 0.0]))
        return _state(rot, pos, np.zeros((n, 3)), root_pos, root_yaw, None)
    pose = np.asarray(pose, dtype=float).reshape(n, 12)
    rot, pred, vel, _ = pose_from_vector(pose, root_pos, root_yaw)
    return _state(rot, ik.fk_global(PARENTS, OFFSETS, rot, pred[0]), vel, root_pos, root_yaw, pose)


def update(state: CharacterState, y: np.ndarray, dt: float = 1.0 / FPS, **options) -> CharacterState:
    """One step of one character from the generator's output ``y`` (GENERATOR_OUTPUT vector): :func:`update_many`."""
    return update_many([state], np.asarray(y, dtype=float)[None], dt, **options)[0]


def update_many(
    states: Sequence[CharacterState],
    y: np.ndarray,
    dt: float = 1.0 / FPS,
    *,
    swing: float = 0.5,
    feedback: str = "predicted",
    foot_lock: bool = True,
    drift: float = 0.3,
    release_frames: float = 6.0,
    contact_threshold: float = 0.4,
) -> list[CharacterState]:
    """One step of every character from its row of the generator's output ``y`` (B, GENERATOR_OUTPUT); the new states.

    Root update, then the pose: FK from the predicted rotations, each bone swung ``swing`` of the way (0..1, by
    angle) towards the bone between the predicted positions; feet in predicted contact (above
    ``contact_threshold``) locked where they touched down, up to ``drift`` metres, released over
    ``release_frames``, by two-bone IK; ground clamp. ``feedback``: "predicted" feeds the network's own pose
    vector back (what it was trained on), "corrected" the cleaned pose (finite-difference velocities).
    The root update, the world axes, the swing and FK run compiled for all characters at once
    (:func:`fightdemo.kernels.character.character_pose`); then the foot locks and leg IK on rotation matrices, and one
    conversion to quaternions at the end.
    """
    if feedback not in ("predicted", "corrected"):
        raise ValueError(f"feedback must be 'predicted' or 'corrected', got {feedback!r}")
    b, release = len(states), dt * FPS / max(release_frames, 1e-9)
    y = np.asarray(y, dtype=float).reshape(b, -1)
    pred = np.ascontiguousarray(y[:, _POSE]).reshape(b, N_JOINTS, 12)
    contact = y[:, _FOOT_CONTACT_COLUMNS] > contact_threshold
    m, pos = np.empty((b, N_JOINTS, 3, 3)), np.empty((b, N_JOINTS, 3))
    wpos, world, predicted_keys = (
        np.empty((b, N_JOINTS, 3)),
        np.empty((b, N_JOINTS, 4, 3)),
        np.empty((b, len(KEY_INDEX), 12)),
    )
    old_root = batch([s.root_pos for s in states])
    root_pos, root_yaw = kernels.character.character_pose(
        pred,
        old_root,
        np.array([s.root_yaw for s in states]),
        np.ascontiguousarray(y[:, _ROOT_UPDATE][:, [DX, DZ, DYAW]]),
        PARENTS_ARR,
        OFFSETS,
        SWUNG,
        float(swing),
        KEY_INDEX,
        m,
        pos,
        wpos,
        world,
        predicted_keys,
    )
    root_yaw = root_yaw.tolist()
    feet, targets, lift = feet_step(
        states, m, pos[:, _FEET], world[:, _FEET, 3], contact, dt, foot_lock, drift, release
    )
    kernels.character.solve_legs(
        m,
        pos,
        targets,
        lift,
        LEGS.start,
        _TOE_OFFSETS,
        ANKLE_HEIGHT,
        TOE_HEIGHT,
    )
    rot = np.empty((b, N_JOINTS, 4))
    kernels.rotation.quaternions(m.reshape(-1, 3, 3), rot.reshape(-1, 4))

    # the root's step and path length of every character at once (vecdot: the same products and sums as ``step @ step``)
    steps = root_pos - old_root
    lengths = np.array([s.history.length[-1] for s in states]) + np.sqrt(np.vecdot(steps, steps))
    velocities = steps / dt
    out, poses = [], np.array(pred) if feedback == "predicted" else None  # the fed-back poses: one copy for all
    for k, s in enumerate(states):
        if feedback == "predicted":  # the network's own prediction: the clean, self-consistent trajectories it was
            keys, pose = predicted_keys[k], poses[k]  # trained on
        else:
            vel = (pos[k] - s.positions) / dt
            keys, pose = world_keys(rot[k], pos[k], vel), pose_vector(rot[k], pos[k], vel, root_pos[k], root_yaw[k])
        history = s.history.push(root_pos[k], root_yaw[k], velocities[k], lengths[k], keys)
        out.append(CharacterState(root_pos[k], root_yaw[k], rot[k], pos[k], pose, feet[k], history, s.frame + 1))
    return out


def batch(arrays: list[np.ndarray]) -> np.ndarray:
    """np.stack of same-shaped arrays along a new first axis, without the copy for a single array (one fighter: a
    read-only use of a view with a leading axis). The per-step code gathers the fighters' state with it."""
    return np.asarray(arrays[0])[None] if len(arrays) == 1 else np.array(arrays)


def fk_matrices(m: np.ndarray, root_pos: np.ndarray) -> np.ndarray:
    """Joint positions (..., 21, 3) of global rotation matrices ``m`` (..., 21, 3, 3), the hips at ``root_pos`` (exact
    bone lengths).

    Every joint is the root plus the bones of its ancestors: one product with the (21, 20) ancestry matrix. (The
    step's FK runs compiled in :func:`fightdemo.kernels.character.character_pose`; tests compare the two.)
    """
    bones = np.einsum("...jab,jb->...ja", m[..., _BONE_PARENTS, :, :], _BONE_OFFSETS)
    return root_pos[..., None, :] + _ANCESTRY @ bones


def solve_legs(
    m: np.ndarray, pos: np.ndarray, targets: np.ndarray, lift: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Two-bone IK of both legs to foot targets (..., 2, 3) on rotation matrices (..., 21, 3, 3); feet keep their global
    rotations.

    Ankles and toes stay ``lift`` (..., 2) above their floor heights. Returns new arrays (:func:`_solve_legs` works in
    place).
    """
    m, pos = m.copy(), pos.copy()
    n = math.prod(m.shape[:-3]) * 2
    _solve_legs(
        m, pos, np.reshape(targets, (n, 3)).tolist(), np.broadcast_to(lift, m.shape[:-3] + (2,)).reshape(n).tolist()
    )
    return m, pos


def _solve_legs(m: np.ndarray, pos: np.ndarray, targets: list[list[float]], lift: list[float]) -> None:
    """:func:`solve_legs` in place, targets and lifts listed leg by leg (character, side).

    A handful of legs per step: each chain's IK runs in plain floats (:func:`ik.two_bone_floats`).
    """
    shape = m.shape[:-3] + (2, 4)
    m_legs, legs = (
        m[..., LEGS, :, :].reshape(shape + (3, 3)),
        pos[..., LEGS, :].reshape(shape + (3,)),
    )  # views (side, bone)
    toe_rel = np.einsum("...jab,jb->...ja", m_legs[..., 2, :, :], _TOE_OFFSETS)
    n = len(targets)
    new, old_bones, new_bones = [], [], []
    for (a, b, c, _), toe, t, up, hint in zip(
        legs.reshape(n, 4, 3).tolist(),
        toe_rel.reshape(n, 3).tolist(),
        targets,
        lift,
        m_legs[..., 1, :, 2].reshape(n, 3).tolist(),
        strict=True,
    ):
        t = [t[0], max(t[1], max(ANKLE_HEIGHT, TOE_HEIGHT - toe[1]) + up), t[2]]
        ab, bc = [b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - b[0], c[1] - b[1], c[2] - b[2]]
        l1 = math.sqrt(ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2])
        l2 = math.sqrt(bc[0] * bc[0] + bc[1] * bc[1] + bc[2] * bc[2])
        b_new, c_new = ik.two_bone_floats(a, c, l1, l2, t, ab, hint)
        new += (*a, *b_new, *c_new, c_new[0] + toe[0], c_new[1] + toe[1], c_new[2] + toe[2])
        old_bones += (ab, bc)
        new_bones += (
            [b_new[0] - a[0], b_new[1] - a[1], b_new[2] - a[2]],
            [c_new[0] - b_new[0], c_new[1] - b_new[1], c_new[2] - b_new[2]],
        )
    legs[...] = np.array(new).reshape(legs.shape)
    m_legs[..., :2, :, :] = (
        rotmat.swing_floats(old_bones, new_bones).reshape(m_legs.shape[:-3] + (2, 3, 3)) @ m_legs[..., :2, :, :]
    )


# ---------------------------------------------------------------------------------------------- generator input


def past_control(state: CharacterState) -> tuple[np.ndarray, np.ndarray]:
    """The 6 past samples of the control series from the history, in the current root space: root (6, 8), keys (6, 11,
    12)."""
    h, s = state.history, PAST_SAMPLES
    return history_in_root_space(
        h.root_pos[s],
        h.root_yaw[s],
        h.root_vel[s],
        h.length[s],
        h.keys[s],
        state.root_pos,
        state.root_yaw,
        float(h.length[-1]),
    )


def generator_input(state: CharacterState, future: Series) -> np.ndarray:
    """The generator's input vector (float32): past from the history, present + future from the mixed series, pose,
    gating."""
    return generator_inputs([state], [future])[0]


def generator_inputs(
    states: Sequence[CharacterState], futures: Sequence[Series], to_root: np.ndarray | None = None
) -> np.ndarray:
    """The generator's input rows (B, input size) of several characters at once (:func:`generator_input`).

    ``to_root``: the characters' ``rotmat.yaw_matrices(root_yaw)`` when the caller has them (the step shares them).
    The past samples go into the root spaces compiled
    (:func:`fightdemo.kernels.root_space.root_space`, the arithmetic of
    :func:`history_in_root_space`).
    """
    hs, s, b = [st.history for st in states], _PAST, len(states)
    origin, yaw = batch([st.root_pos for st in states]), np.array([st.root_yaw for st in states])
    if to_root is None:
        to_root = rotmat.yaw_matrices(yaw)
    past_root, past_keys = np.empty((b, PRESENT, len(ROOT_FIELDS))), np.empty((b, PRESENT) + hs[0].keys.shape[1:])
    kernels.root_space.root_space(
        batch([h.root_pos[s] for h in hs]),
        batch([h.root_yaw[s] for h in hs]),
        batch([h.root_vel[s] for h in hs]),
        batch([h.length[s] for h in hs]),
        to_root,
        origin,
        yaw,
        np.array([h.length[-1] for h in hs]),
        past_root,
    )
    kernels.root_space.keys_root_space(batch([h.keys[s] for h in hs]), to_root, origin, past_keys)
    keys = np.concatenate([past_keys, batch([f.keys for f in futures])], axis=1)
    x = GENERATOR_INPUT.empty((b,))
    x[:, _INPUT_SLICES["control_root"]] = np.concatenate([past_root, batch([f.root for f in futures])], axis=1).reshape(
        b, -1
    )
    x[:, _INPUT_SLICES["control_keys"]] = keys.reshape(b, -1)
    x[:, _INPUT_SLICES["pose"]] = batch([st.pose for st in states]).reshape(b, -1)
    x[:, _INPUT_SLICES["gating"]] = gating(keys).reshape(b, -1)
    return x


# ---------------------------------------------------------------------------------------------- export


def to_bvh(
    motion: Sequence[CharacterState] | tuple[np.ndarray, np.ndarray], fps: float = FPS, scale: float = 1.0
) -> Bvh:
    """The motion as a BVH on the canonical skeleton: states, or (global rotations (T, 21, 4), positions (T, 21, 3)).

    ``scale`` multiplies lengths (1: metres, 100: centimetres).
    """
    if isinstance(motion, tuple):
        rot, pos = (np.asarray(a, dtype=float) for a in motion)
    else:
        rot = np.stack([s.rotations for s in motion])
        pos = np.stack([s.positions for s in motion])
    local = local_from_global(PARENTS, rot)
    ends = {CANONICAL.index(n): o * scale for n, o in END_OFFSETS.items()}
    return from_transforms(
        list(CANONICAL.names), list(PARENTS), OFFSETS * scale, local, pos[:, 0] * scale, fps, end_sites=ends
    )
