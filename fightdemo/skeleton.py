"""The canonical 21-joint skeleton every clip is retargeted onto, and forward kinematics.

Rest pose: a T-pose facing +Z, Y up, left side on +X, metres, every joint's global
rotation the identity. Proportions follow the Bandai Namco actor, made left/right symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo import quat


@dataclass(frozen=True)
class Skeleton:
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (J, 3) rest offset of each joint from its parent

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def bone_lengths(self) -> np.ndarray:
        return np.linalg.norm(self.offsets, axis=-1)


def fk(
    parents: tuple[int, ...], offsets: np.ndarray, local_rot: np.ndarray, root_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (..., J, 4) and positions (..., J, 3) from local rotations.

    Joint 0 is the root, placed at ``root_pos`` (..., 3); parents precede children.
    ``offsets`` is (J, 3) or per frame (..., J, 3).
    """
    grot = np.empty_like(local_rot)
    gpos = np.empty(local_rot.shape[:-1] + (3,))
    grot[..., 0, :] = local_rot[..., 0, :]
    gpos[..., 0, :] = root_pos
    for j in range(1, len(parents)):
        p = parents[j]
        grot[..., j, :] = quat.mul(grot[..., p, :], local_rot[..., j, :])
        gpos[..., j, :] = gpos[..., p, :] + quat.rotate(
            grot[..., p, :], np.broadcast_to(offsets[..., j, :], gpos[..., p, :].shape)
        )
    return grot, gpos


def local_from_global(parents: tuple[int, ...], global_rot: np.ndarray) -> np.ndarray:
    local = global_rot.copy()
    for j in range(1, len(parents)):
        local[..., j, :] = quat.mul(quat.inv(global_rot[..., parents[j], :]), global_rot[..., j, :])
    return local


_JOINTS: list[tuple[str, str | None, tuple[float, float, float]]] = [
    ("Hips", None, (0.0, 0.0, 0.0)),
    ("Spine", "Hips", (0.0, 0.157, 0.0)),
    ("Chest", "Spine", (0.0, 0.090, 0.0)),
    ("Neck", "Chest", (0.0, 0.164, 0.0)),
    ("Head", "Neck", (0.0, 0.065, 0.0)),
    ("Shoulder_L", "Chest", (0.050, 0.130, 0.0)),
    ("UpperArm_L", "Shoulder_L", (0.110, 0.0, 0.0)),
    ("LowerArm_L", "UpperArm_L", (0.243, 0.0, 0.0)),
    ("Hand_L", "LowerArm_L", (0.223, 0.0, 0.0)),
    ("Shoulder_R", "Chest", (-0.050, 0.130, 0.0)),
    ("UpperArm_R", "Shoulder_R", (-0.110, 0.0, 0.0)),
    ("LowerArm_R", "UpperArm_R", (-0.243, 0.0, 0.0)),
    ("Hand_R", "LowerArm_R", (-0.223, 0.0, 0.0)),
    ("UpperLeg_L", "Hips", (0.095, -0.022, 0.0)),
    ("LowerLeg_L", "UpperLeg_L", (0.0, -0.391, 0.0)),
    ("Foot_L", "LowerLeg_L", (0.0, -0.410, 0.0)),
    ("Toes_L", "Foot_L", (0.0, -0.055, 0.105)),
    ("UpperLeg_R", "Hips", (-0.095, -0.022, 0.0)),
    ("LowerLeg_R", "UpperLeg_R", (0.0, -0.391, 0.0)),
    ("Foot_R", "LowerLeg_R", (0.0, -0.410, 0.0)),
    ("Toes_R", "Foot_R", (0.0, -0.055, 0.105)),
]

_names = tuple(n for n, _, _ in _JOINTS)
CANONICAL = Skeleton(
    names=_names,
    parents=tuple(-1 if p is None else _names.index(p) for _, p, _ in _JOINTS),
    offsets=np.array([o for _, _, o in _JOINTS]),
)

# End points of the leaf joints in the canonical rest pose (for rendering and retarget aims).
END_OFFSETS = {
    "Head": np.array([0.0, 0.20, 0.0]),
    "Hand_L": np.array([0.09, 0.0, 0.0]),
    "Hand_R": np.array([-0.09, 0.0, 0.0]),
    "Toes_L": np.array([0.0, 0.0, 0.06]),
    "Toes_R": np.array([0.0, 0.0, 0.06]),
}

KEY_JOINTS = (
    "Hips",
    "Chest",
    "Head",
    "LowerArm_L",
    "LowerArm_R",
    "Hand_L",
    "Hand_R",
    "LowerLeg_L",
    "LowerLeg_R",
    "Foot_L",
    "Foot_R",
)
CONTACT_JOINTS = ("Foot_L", "Foot_R", "Hand_L", "Hand_R")


def mirror_indices(names: tuple[str, ...]) -> np.ndarray:
    """For each joint, the index of its left/right counterpart (itself when central)."""

    def swap(n: str) -> str:
        return n[:-2] + "_R" if n.endswith("_L") else n[:-2] + "_L" if n.endswith("_R") else n

    return np.array([names.index(swap(n)) for n in names])


def rest_positions(skel: Skeleton = CANONICAL) -> np.ndarray:
    return fk(skel.parents, skel.offsets, quat.identity((len(skel.names),)), np.zeros(3))[1]


def hip_height(skel: Skeleton = CANONICAL) -> float:
    """Standing height of the hips above the toes' ground contact."""
    rest = rest_positions(skel)
    return float(rest[0, 1] - rest[skel.index("Toes_L"), 1] + TOE_HEIGHT)


TOE_HEIGHT = 0.025  # toe joint centre above the floor when the foot is flat
