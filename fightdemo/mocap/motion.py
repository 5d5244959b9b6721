"""A clip on the canonical skeleton, and resampling it to the simulation rate."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from fightdemo import quat
from fightdemo.skeleton import CANONICAL, fk


@dataclass
class Motion:
    """Local joint rotations (T, 21, 4) on :data:`CANONICAL` plus the Hips position (T, 3), metres, Y up."""

    name: str
    rotations: np.ndarray
    hips: np.ndarray
    fps: float = 30.0
    source: str = ""
    path: str = ""
    info: dict = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return self.rotations.shape[0]

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        return fk(CANONICAL.parents, CANONICAL.offsets, self.rotations, self.hips)


def resample(m: Motion, fps: float = 30.0) -> Motion:
    """Resample to ``fps``: rotations by slerp, the hips by linear interpolation, over the same duration."""
    if abs(m.fps - fps) < 1e-3 * fps:
        return replace(m, fps=fps)
    duration = (m.frames - 1) / m.fps
    n = int(np.floor(duration * fps + 1e-6)) + 1
    t = np.arange(n) * (m.fps / fps)
    i0 = np.clip(np.floor(t).astype(int), 0, m.frames - 1)
    i1 = np.minimum(i0 + 1, m.frames - 1)
    a = t - i0
    rot = quat.unroll(m.rotations, axis=0)
    rotations = quat.slerp(rot[i0], rot[i1], np.broadcast_to(a[:, None], rot[i0].shape[:-1]))
    hips = m.hips[i0] * (1 - a)[:, None] + m.hips[i1] * a[:, None]
    return replace(m, rotations=rotations, hips=hips, fps=fps)
