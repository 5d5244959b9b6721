"""Compiled kernels (numba, compile cache on disk) for the step's stages that numpy runs as many small array
operations: the locomotion module's springs, root spaces and phases, the generator input's past samples, and the
character update (world axes, bone swing, FK, leg IK, quaternions).

No fastmath: every kernel is IEEE double arithmetic. ``rotate`` does numpy's operations in numpy's order, bit for
bit; the others compute the numpy code's formulas in a natural order (a 3-term sum where numpy's BLAS product may
fuse multiply-adds, libm's sin/cos/atan2), so their last bits may differ. Those that build network inputs are
rounded to float32 anyway (the showcase's motion stayed bit for bit the same); the character update moved the
showcase's joints by at most 8.2e-9 m (``fightdemo/evals/motion_diff.py``). tests/test_kernels.py compares every
kernel with the numpy code it replaced.

One module per stage of the step: :mod:`.rotation` (shared rotation helpers), :mod:`.series` (the behaviour logic's
series transforms), :mod:`.root_space` (the network inputs' root spaces), :mod:`.locomotion`, :mod:`.layering` (every
fighter's layers mixed in one call), :mod:`.character` (the pose, the foot locks, the legs' IK) and :mod:`.contacts`.

numba caches them next to this file (``__pycache__``, or ``NUMBA_CACHE_DIR``, or the user's cache where the package
is read-only). The package ships them compiled (:mod:`.shipped`): a first start copies those into the cache; where
they do not fit (another numba, Python or platform), :mod:`fightdemo.warmup` compiles them ahead of the first step,
with a line saying so. ``FIGHTDEMO_NO_SHIPPED_KERNELS=1`` turns the shipped kernels off: nothing copied, and the
kernels compile for this host's own CPU.
"""

from __future__ import annotations

import os

# LLVM's optimisation level 1 instead of numba's default 3: the kernels are short loops over small arrays that O3's
# vectorising and unrolling does not speed up, while it makes the first start compile for longer. Measured here (an
# empty cache, one process): 14.8 s at O3, 10.4 s at O1, the showcase's motion hash the same and its step time within
# the run-to-run spread (1.66-2.05 ms at O3, 1.44-2.12 at O1). Set before the stage modules import numba, and not
# over a NUMBA_OPT the user set.
os.environ.setdefault("NUMBA_OPT", "1")
from fightdemo.kernels import shipped  # noqa: E402

USE_SHIPPED = not os.environ.get("FIGHTDEMO_NO_SHIPPED_KERNELS") and shipped.fits_platform()
# Where the shipped kernels fit this platform: numba's generic CPU rather than this host's, the portable code they
# were compiled as. No fastmath means no reordered arithmetic: the golden showcase and AI run measured the same
# motion hashes as with the host's own code (AMD EPYC). A user's own NUMBA_CPU_NAME is kept (then nothing fits).
if USE_SHIPPED:
    os.environ.setdefault("NUMBA_CPU_NAME", "generic")

MODULES = shipped.STAGES
# the shipped compiled kernels copied into numba's cache before the stage modules import (some compile at import)
SEEDED = bool(USE_SHIPPED and shipped.seed())

from fightdemo.kernels import character, contacts, layering, locomotion, root_space, rotation, series  # noqa: E402

__all__ = ["character", "contacts", "layering", "locomotion", "root_space", "rotation", "series"]
