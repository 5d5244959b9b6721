"""The behaviour logic's series transforms: a clip module's future series turned about the root per sample (the idle
stance's lock-on turn, a strike's swing onto its target), a strike's limb shifted onto its target, an avoidance or
reaction clip's path bent.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced. The callers take the sines and cosines with numpy and hand them in.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def rotate_series(root, keys, c, s, angle, keys_only):  # pragma: no cover
    """``targeting.rotate_arrays`` in place: every sample i of ``root`` (7, 8: px, pz, dx, dz, vx, vz, length, angle)
    and ``keys`` (7, K, 12: four x, y, z vectors per key joint) turned about the vertical by ``angle[i]`` (cosine
    ``c[i]``, sine ``s[i]``); ``keys_only`` leaves the root as it is."""
    for i in range(keys.shape[0]):
        ci, si = c[i], s[i]
        for j in range(keys.shape[1]):
            for v in range(4):
                x, z = keys[i, j, 3 * v], keys[i, j, 3 * v + 2]
                keys[i, j, 3 * v] = ci * x + si * z
                keys[i, j, 3 * v + 2] = ci * z - si * x
        if not keys_only:
            for e in range(3):
                x, z = root[i, 2 * e], root[i, 2 * e + 1]
                root[i, 2 * e] = ci * x + si * z
                root[i, 2 * e + 1] = ci * z - si * x
            root[i, 7] = root[i, 7] + angle[i]


@njit(cache=True)
def shift_columns(flat, w, columns, share, shift):  # pragma: no cover
    """``targeting.redirect_arrays``' limb shift in place: ``flat[i, columns[k]] += (w[i] * share[k]) * shift[k]``
    for every sample i of ``flat`` (7, K * 12)."""
    for i in range(flat.shape[0]):
        for k in range(columns.shape[0]):
            flat[i, columns[k]] += (w[i] * share[k]) * shift[k]


@njit(cache=True)
def bend_series(root, keys, c, s, px, pz, vx, vz, kpx, kpz, kvx, kvz):  # pragma: no cover
    """``matching.bend_path`` in place: the root positions (columns px, pz) and velocities (vx, vz) of ``root`` (7, 8)
    turned by the angle of cosine ``c`` and sine ``s``; every key joint of ``keys`` (7, K, 12) carried along by the
    root's shift (columns kpx, kpz) and velocity change (kvx, kvz)."""
    for i in range(root.shape[0]):
        x, z = root[i, px], root[i, pz]
        nx, nz = c * x + s * z, c * z - s * x
        root[i, px], root[i, pz] = nx, nz
        dx, dz = nx - x, nz - z
        x, z = root[i, vx], root[i, vz]
        nx, nz = c * x + s * z, c * z - s * x
        root[i, vx], root[i, vz] = nx, nz
        ex, ez = nx - x, nz - z
        for j in range(keys.shape[1]):
            keys[i, j, kpx] += dx
            keys[i, j, kpz] += dz
            keys[i, j, kvx] += ex
            keys[i, j, kvz] += ez
