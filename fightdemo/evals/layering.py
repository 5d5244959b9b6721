"""The paper's central claim, measured: layering control series through the generator against naive
pose-level layering (per-bone override of joint rotations, as game engines layer clips).

For each pair of behaviours the same reference clips are combined both ways; the result is scored for
foot skating (horizontal travel of a planted foot), ground penetration, jitter (mean joint jerk) and how
well the layered channels follow their sources.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fightdemo import ik, quat
from fightdemo.character import generator_input, initial_state, update
from fightdemo.features import KEY_INDEX, extract_root, generator_pairs, pose, world_frames
from fightdemo.layering import Series
from fightdemo.layout import FPS, GENERATOR_INPUT, POS, PRESENT
from fightdemo.mocap.library import load_motion, read_index
from fightdemo.mocap.motion import Motion
from fightdemo.nets.runtime import ModelRuntime
from fightdemo.skating import foot_skating
from fightdemo.skeleton import CANONICAL, KEY_JOINTS, TOE_HEIGHT, fk

ARMS = ("Shoulder", "UpperArm", "LowerArm", "Hand")
SPINE = ("Spine", "Chest", "Neck", "Head")
LEGS = ("UpperLeg", "LowerLeg", "Foot", "Toes")


@dataclass(frozen=True)
class Pair:
    name: str
    base: str  # clip name pattern giving the root and every channel the donor does not
    donor: str | None  # clip giving ``limbs``
    limbs: tuple[str, ...]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # additive offset on the donor limbs (root space, m)


PAIRS = (
    Pair("walk + punch", "dataset-1_walk_normal_001", "dataset-1_punch_normal_002", ARMS + SPINE[:2]),
    Pair("kick legs + punch arms", "dataset-1_kick_normal_001", "dataset-1_punch_normal_002", ARMS),
    Pair("idle + punch", "Idle_Ready", "dataset-1_punch_normal_002", ARMS + SPINE[:2]),
    Pair("punch + height offset", "dataset-1_punch_normal_002", "dataset-1_punch_normal_002", ARMS, (0.0, -0.25, 0.0)),
)


def _joints(limbs: tuple[str, ...]) -> list[int]:
    names = [f"{n}_{s}" if n in ARMS + LEGS else n for n in limbs for s in ("L", "R")]
    return sorted({CANONICAL.index(n) for n in names if n in CANONICAL.names})


def _keys(limbs: tuple[str, ...]) -> list[int]:
    return [k for k, n in enumerate(KEY_JOINTS) if CANONICAL.index(n) in _joints(limbs)]


def naive(base: Motion, donor: Motion, limbs: tuple[str, ...], offset: np.ndarray, frames: int) -> np.ndarray:
    """World joint positions (T, 21, 3) of per-bone rotation override (+ arm IK towards an offset hand)."""
    rot = base.rotations[:frames].copy()
    j = _joints(limbs)
    rot[:, j] = donor.rotations[:frames, j]
    grot, pos = fk(CANONICAL.parents, CANONICAL.offsets, rot, base.hips[:frames])
    if np.any(offset):
        root = extract_root(pos)
        world = quat.rotate(root.rot, np.broadcast_to(offset, (len(pos), 3)))
        for s in "LR":
            a, b, c = (CANONICAL.index(f"{n}_{s}") for n in ("UpperArm", "LowerArm", "Hand"))
            pos[:, b], pos[:, c] = ik.two_bone(pos[:, a], pos[:, b], pos[:, c], pos[:, c] + world)
    return pos


def neural(
    generator: ModelRuntime, base: Motion, donor: Motion, limbs: tuple[str, ...], offset: np.ndarray, frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (T, 21, 3) and root-space poses of the generator following the layered control series."""
    xb, _ = generator_pairs(base)
    xd, _ = generator_pairs(donor)
    n = min(frames, len(xb), len(xd))
    kb = np.array(GENERATOR_INPUT.get(xb[:n], "control_keys"))
    kd = GENERATOR_INPUT.get(xd[:n], "control_keys")
    sel = _keys(limbs)
    kb[:, :, sel] = kd[:, :, sel]
    kb[:, :, sel, POS] += offset
    rb = GENERATOR_INPUT.get(xb[:n], "control_root")
    state = initial_state(GENERATOR_INPUT.get(xb[0], "pose"))
    out, local = [], []
    for i in range(n):
        x = generator_input(state, Series(rb[i, PRESENT:], kb[i, PRESENT:]))
        y, _ = generator.run(x[None])
        state = update(state, y[0])
        out.append(state.positions.copy())
        inv = quat.inv(quat.from_yaw(np.array(state.root_yaw)))
        local.append(quat.rotate(inv, state.positions - state.root_pos))
    return np.stack(out), np.stack(local)


def penetration(pos: np.ndarray) -> float:
    """Mean depth (cm) of the toes below where a flat foot puts them (2.5 cm above the floor)."""
    toes = pos[:, [CANONICAL.index("Toes_L"), CANONICAL.index("Toes_R")], 1]
    return 100.0 * float(np.maximum(TOE_HEIGHT - toes, 0.0).mean())


def jitter(pos: np.ndarray, fps: float = FPS) -> float:
    """Mean magnitude of the joints' jerk (third derivative of position), m/s^3."""
    jerk = np.diff(pos, n=3, axis=0) * fps**3
    return float(np.linalg.norm(jerk, axis=-1).mean())


def tracking(local: np.ndarray, base: Motion, donor: Motion, limbs: tuple[str, ...], offset: np.ndarray) -> float:
    """Mean distance (cm) of the key joints, in root space, from their sources (donor limbs + offset, else base)."""
    n = len(local)
    fb, fd = world_frames(base), world_frames(donor)
    ref = pose(fb, np.arange(n))[..., POS]
    ref_d = pose(fd, np.arange(n))[..., POS]
    sel = _joints(limbs)
    ref[:, sel] = ref_d[:, sel] + offset
    keys = KEY_INDEX
    return 100.0 * float(np.linalg.norm(local[:, keys] - ref[:, keys], axis=-1).mean())


def _find(library: str | Path, pattern: str) -> Motion:
    entries = read_index(library)
    for e in entries:
        if e["name"] == pattern or e["name"].startswith(pattern):
            return load_motion(library, e)
    raise ValueError(f"{library}: no clip named {pattern!r} for the layering evaluation")


def evaluate_layering(
    library: str | Path, generator: ModelRuntime, out: str | Path, frames: int = 150, pairs: tuple[Pair, ...] = PAIRS
) -> dict:
    """Score every pair both ways; write README.md (table), results.json and layering.png to ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for p in pairs:
        t0 = time.perf_counter()
        base, donor = _find(library, p.base), _find(library, p.donor or p.base)
        n = min(frames, base.frames - 1, donor.frames - 1)
        offset = np.asarray(p.offset, float)
        ours_world, ours_local = neural(generator, base, donor, p.limbs, offset, n)
        naive_world = naive(base, donor, p.limbs, offset, n)
        root = extract_root(naive_world)
        naive_local = quat.rotate(quat.inv(root.rot)[:, None], naive_world - root.pos[:, None])
        row = {}
        for name, world, local in (("ours", ours_world, ours_local), ("naive", naive_world, naive_local)):
            row[name] = {
                "foot_skating_cm_per_s": foot_skating(world),
                "penetration_cm": penetration(world),
                "jitter_m_per_s3": jitter(world),
                "tracking_cm": tracking(local, base, donor, p.limbs, offset),
            }
        row["clips"] = [base.name, donor.name]
        row["frames"] = n
        row["seconds"] = time.perf_counter() - t0
        results[p.name] = row
    _write(out, results)
    return results


METRICS = (
    ("foot_skating_cm_per_s", "foot skating (cm/s)"),
    ("penetration_cm", "penetration (cm)"),
    ("jitter_m_per_s3", "jitter (m/s³)"),
    ("tracking_cm", "tracking (cm)"),
)


def _write(out: Path, results: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    head = "| pair | frames | " + " | ".join(f"{label} ours | naive" for _, label in METRICS) + " |"
    rows = [head, "| --- | ---: | " + " | ".join("---: | ---:" for _ in METRICS) + " |"]
    for name, r in results.items():
        cells = " | ".join(f"{r['ours'][k]:.2f} | {r['naive'][k]:.2f}" for k, _ in METRICS)
        rows.append(f"| {name} | {r['frames']} | {cells} |")
    text = [
        "# Neural layering vs naive pose-level layering",
        "",
        "Each pair combines the same reference clips twice: through the motion generator (ours: the layered "
        "control series drives the generator, the character update locks the feet) and by per-bone override of "
        "joint rotations (naive, as game engines layer clips; the height offset by arm IK). Foot skating: "
        "horizontal toe travel while a foot is planted, per second. Penetration: mean depth of the toes below "
        "their flat-foot height. Jitter: mean joint jerk. Tracking: mean distance of the key joints from their "
        "source channels in root space.",
        "",
        *rows,
        "",
        "Clips: " + "; ".join(f"{n}: `{r['clips'][0]}` + `{r['clips'][1]}`" for n, r in results.items()),
        "",
        "![layering](layering.png)",
        "",
    ]
    (out / "README.md").write_text("\n".join(text))
    (out / "results.json").write_text(json.dumps(results, indent=1))
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.6))
    names = list(results)
    x = np.arange(len(names))
    for ax, (k, label) in zip(axes, METRICS, strict=True):
        ax.bar(x - 0.2, [results[n]["ours"][k] for n in names], 0.4, label="ours (generator)")
        ax.bar(x + 0.2, [results[n]["naive"][k] for n in names], 0.4, label="naive pose layering")
        ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
        ax.set_title(label, fontsize=10)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "layering.png", dpi=90)
    plt.close(fig)
