"""Linear-blend skinning in numpy: the reference the shader is tested against, and a CPU fallback."""

from __future__ import annotations

import numpy as np

from fightdemo import quat
from fightdemo.render.mannequin import Mesh


def joint_matrices(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(..., J, 4, 4) global joint transforms from global rotations (..., J, 4) and positions (..., J, 3)."""
    m = np.zeros(rotations.shape[:-1] + (4, 4))
    m[..., :3, :3] = quat.to_matrix(rotations)
    m[..., :3, 3] = positions
    m[..., 3, 3] = 1.0
    return m


def skin_matrices(rotations: np.ndarray, positions: np.ndarray, inverse_bind: np.ndarray) -> np.ndarray:
    """(..., J, 4, 4) skin matrices: global joint transform times inverse bind matrix."""
    return joint_matrices(rotations, positions) @ inverse_bind


def skin(
    positions: np.ndarray, normals: np.ndarray, joints: np.ndarray, weights: np.ndarray, skin_mats: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Skinned positions and unit normals (V, 3) of bind-pose vertices under skin matrices (J, 4, 4)."""
    m = np.einsum("vk,vkij->vij", weights.astype(float), skin_mats[joints.astype(np.intp)])
    p = np.einsum("vij,vj->vi", m[:, :3, :3], positions) + m[:, :3, 3]
    n = np.einsum("vij,vj->vi", m[:, :3, :3], normals)
    return p, n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def skin_mesh(
    mesh: Mesh, rotations: np.ndarray, positions: np.ndarray, inverse_bind: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Skinned positions and normals of ``mesh`` for one pose (global rotations (J, 4), positions (J, 3))."""
    return skin(
        mesh.positions, mesh.normals, mesh.joints, mesh.weights, skin_matrices(rotations, positions, inverse_bind)
    )
