"""The behaviour logic's series transforms: a clip module's future series turned about the root per sample (the idle
stance's lock-on turn, a strike's swing onto its target), a strike's limb shifted onto its target, an avoidance or
reaction clip's path bent.

Compiled with numba (:mod:`fightdemo.kernels`: no fastmath, cached on disk); tests/test_kernels.py compares each with
the numpy code it replaced. The callers take the sines and cosines with numpy and hand them in.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def rotate_series(root, keys, c, s, angle, keys_only, root_x, root_z, root_angle, key_x, key_z):  # pragma: no cover
    """``targeting.rotate_arrays`` in place: every sample i of ``root`` (7, 8) and ``keys`` (7, K, 12) turned about
    the vertical by ``angle[i]`` (cosine ``c[i]``, sine ``s[i]``): the root's x, z pairs (columns ``root_x[e]``,
    ``root_z[e]``: position, direction, velocity) and its yaw (``root_angle``); each key joint's x, z pairs
    (``key_x[v]``, ``key_z[v]``: position, forward, up, velocity). ``keys_only`` leaves the root as it is."""
    for i in range(keys.shape[0]):
        ci, si = c[i], s[i]
        for j in range(keys.shape[1]):
            for v in range(key_x.shape[0]):
                x, z = keys[i, j, key_x[v]], keys[i, j, key_z[v]]
                keys[i, j, key_x[v]] = ci * x + si * z
                keys[i, j, key_z[v]] = ci * z - si * x
        if not keys_only:
            for e in range(root_x.shape[0]):
                x, z = root[i, root_x[e]], root[i, root_z[e]]
                root[i, root_x[e]] = ci * x + si * z
                root[i, root_z[e]] = ci * z - si * x
            root[i, root_angle] = root[i, root_angle] + angle[i]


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
