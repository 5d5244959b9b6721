"""World samples into a fighter's root space (position, yaw, velocity, path length; the key joints): the locomotion
network's and the generator's input trajectories.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def root_space(root_pos, root_yaw, root_vel, length, to_root, origin, yaw, length_now, out):  # pragma: no cover
    """``layering.history_in_root_space``'s root channel: samples (B, N, ...) world -> ``out`` (B, N, 8) in the root
    spaces (origin (B, 3), yaw (B,), ``to_root`` = ``rotmat.yaw_matrices(yaw)``)."""
    for b in range(root_pos.shape[0]):
        m = to_root[b]
        for i in range(root_pos.shape[1]):
            d0, d1, d2 = (
                root_pos[b, i, 0] - origin[b, 0],
                root_pos[b, i, 1] - origin[b, 1],
                root_pos[b, i, 2] - origin[b, 2],
            )
            v0, v1, v2 = root_vel[b, i, 0], root_vel[b, i, 1], root_vel[b, i, 2]
            ang = root_yaw[b, i] - yaw[b]
            out[b, i, 0] = d0 * m[0, 0] + d1 * m[1, 0] + d2 * m[2, 0]
            out[b, i, 1] = d0 * m[0, 2] + d1 * m[1, 2] + d2 * m[2, 2]
            out[b, i, 2] = math.sin(ang)
            out[b, i, 3] = math.cos(ang)
            out[b, i, 4] = v0 * m[0, 0] + v1 * m[1, 0] + v2 * m[2, 0]
            out[b, i, 5] = v0 * m[0, 2] + v1 * m[1, 2] + v2 * m[2, 2]
            out[b, i, 6] = length[b, i] - length_now[b]
            out[b, i, 7] = ang


@njit(cache=True)
def keys_root_space(keys, to_root, origin, out):  # pragma: no cover
    """``history_in_root_space``'s key channels: world POS/FWD/UP/VEL rows (B, N, K, 12) -> ``out`` in the root
    spaces (positions relative to ``origin`` (B, 3), all four vectors rotated by ``to_root`` (B, 3, 3))."""
    for b in range(keys.shape[0]):
        m = to_root[b]
        for i in range(keys.shape[1]):
            for k in range(keys.shape[2]):
                for part in range(4):
                    o = 3 * part
                    x, y, z = keys[b, i, k, o], keys[b, i, k, o + 1], keys[b, i, k, o + 2]
                    if part == 0:
                        x, y, z = x - origin[b, 0], y - origin[b, 1], z - origin[b, 2]
                    for j in range(3):
                        out[b, i, k, o + j] = x * m[0, j] + y * m[1, j] + z * m[2, j]
