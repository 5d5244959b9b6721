"""Soak test: minutes of seeded random input through the whole step, checking what must always hold.

No NaN, every fighter upright (head above hips), bone lengths exact (FK), and memory flat: the resident
set size is sampled every simulated minute after a warm-up minute, and its growth is reported.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import Models
from fightdemo.game.sim import step
from fightdemo.input.script import ScriptInput, random_script
from fightdemo.skeleton import CANONICAL

_HEAD, _HIPS = CANONICAL.index("Head"), CANONICAL.index("Hips")
_PARENTS = list(CANONICAL.parents[1:])


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc (Linux); NaN where it is not available."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return float("nan")
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(models: Models, seconds: float, fighters: int = 1, seed: int = 0, progress: bool = False) -> dict:
    """Run ``seconds`` of random scripted input for ``fighters`` fighters; the invariants' worst values and memory."""
    script = ScriptInput(random_script(seconds, seed=seed, fighters=tuple(range(1, fighters + 1))))
    fs = [new_fighter(models, np.array([0.0, 0.0, 2.5 * k]), np.pi * k, seed=seed + k) for k in range(fighters)]
    frames = script.frames
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=frames, unit="frame", desc="soak")
    worst_upright, worst_bone, finite = np.inf, 0.0, True
    memory: list[float] = []
    t0 = time.perf_counter()
    for frame in range(frames):
        fs, _ = step(fs, [script.command(k + 1, frame) for k in range(fighters)], models)
        for f in fs:
            p = f.character.positions
            finite &= bool(np.isfinite(p).all() and np.isfinite(f.character.rotations).all())
            worst_upright = min(worst_upright, float(p[_HEAD, 1] - p[_HIPS, 1]))
            bones = np.sqrt(np.sum((p[1:] - p[_PARENTS]) ** 2, axis=-1))
            worst_bone = max(worst_bone, float(np.abs(bones - CANONICAL.bone_lengths[1:]).max()))
        if frame % (60 * script.fps) == 0:
            memory.append(rss_mb())
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    memory.append(rss_mb())
    after_warmup = memory[1:] if len(memory) > 2 else memory
    return {
        "seconds": seconds,
        "frames": frames,
        "fighters": fighters,
        "seed": seed,
        "finite": finite,
        "min_head_above_hips_m": worst_upright,
        "max_bone_length_error_m": worst_bone,
        "rss_mb": memory,
        "rss_growth_mb": after_warmup[-1] - after_warmup[0],
        "wall_s": time.perf_counter() - t0,
    }
