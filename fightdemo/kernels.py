"""Compiled kernels (numba, compile cache on disk) for the loops numpy runs as many small array operations.

Each kernel does exactly the arithmetic of the numpy code it replaces, operation by operation, in IEEE double
(no fastmath, so no reassociation or fused multiply-adds): the results are bit for bit the same. The first run
compiles them (seconds) and writes the cache next to this file (``__pycache__``, or ``NUMBA_CACHE_DIR`` where the
package is read-only); later runs load it.
"""

from __future__ import annotations

from numba import guvectorize


@guvectorize(
    ["void(float64[:], float64[:], float64[:])"],
    "(q),(v)->(v)",
    cache=True,
    nopython=True,
)
def rotate(q, v, out):  # pragma: no cover - compiled
    """``quat.rotate``: v + w t + u x t with t = 2 (u x v), u the vector part of q (w, x, y, z)."""
    w, u0, u1, u2 = q[0], q[1], q[2], q[3]
    v0, v1, v2 = v[0], v[1], v[2]
    t0 = 2.0 * (u1 * v2 - u2 * v1)
    t1 = 2.0 * (u2 * v0 - u0 * v2)
    t2 = 2.0 * (u0 * v1 - u1 * v0)
    out[0] = v0 + w * t0 + (u1 * t2 - u2 * t1)
    out[1] = v1 + w * t1 + (u2 * t0 - u0 * t2)
    out[2] = v2 + w * t2 + (u0 * t1 - u1 * t0)
