"""Retargeting any mapped skeleton onto the canonical one, by global bone directions.

Each canonical joint j gets its global rotation from its source joint:
``G_can_j(t) = G_src_j(t) * C_j``. The constant calibration ``C_j`` is the rotation that,
averaged over the clip, takes the source joint's frame onto the frame built from the
source's *positions*: the bone towards the joint's child (primary axis) and a body axis
(the hip or shoulder line, or the elbow/knee bend axis). So rest poses may differ freely
(Bandai's bones along local X, CMU's T-pose, the AMP humanoid's hanging arms); twist comes
from the source rotations; bone lengths come from the canonical skeleton; the hips
translation is scaled by the ratio of leg lengths.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from fightdemo import ik, quat
from fightdemo.mocap.bvh import Bvh, BvhError
from fightdemo.mocap.motion import Motion
from fightdemo.skeleton import CANONICAL, END_OFFSETS, TOE_HEIGHT, fk, local_from_global, rest_positions

REQUIRED = (
    "Hips",
    "UpperArm_L",
    "LowerArm_L",
    "UpperArm_R",
    "LowerArm_R",
    "UpperLeg_L",
    "LowerLeg_L",
    "Foot_L",
    "UpperLeg_R",
    "LowerLeg_R",
    "Foot_R",
)


@dataclass(frozen=True)
class SkeletonMap:
    """Canonical joint name -> source joint name, read from a TOML file (``[joints]`` table)."""

    name: str
    joints: dict[str, str]
    path: str = ""


def load_map(path: str | Path) -> SkeletonMap:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: cannot read skeleton map: {e}") from e
    return skeleton_map(path, data.get("joints"), str(data.get("name", path.stem)))


def skeleton_map(path: str | Path, joints: object, name: str) -> SkeletonMap:
    """A :class:`SkeletonMap` of ``joints`` (canonical joint -> source joint or bone name) read from ``path``, checked:
    only canonical joints, the required ones and Spine or Chest among them; errors name the file."""
    if not isinstance(joints, dict) or not all(isinstance(v, str) for v in joints.values()):
        raise ValueError(f'{path}: a skeleton map needs a joints table of canonical = "source" names')
    unknown = sorted(set(joints) - set(CANONICAL.names))
    if unknown:
        raise ValueError(f"{path}: {unknown} are not canonical joints (canonical: {', '.join(CANONICAL.names)})")
    missing = [j for j in REQUIRED if j not in joints]
    if missing or not ({"Spine", "Chest"} & set(joints)):
        raise ValueError(f"{path}: the map must give every required joint; missing {missing or ['Spine or Chest']}")
    return SkeletonMap(name, dict(joints), str(path))


@lru_cache(maxsize=1)
def builtin_maps() -> tuple[SkeletonMap, ...]:
    """The maps shipped in fightdemo/mocap/skeletons (read once per process)."""
    folder = resources.files("fightdemo.mocap") / "skeletons"
    return tuple(
        load_map(Path(str(f))) for f in sorted(folder.iterdir(), key=lambda f: f.name) if f.name.endswith(".toml")
    )


def detect_map(bvh: Bvh, maps: tuple[SkeletonMap, ...] | list[SkeletonMap]) -> SkeletonMap:
    """The map whose source joints all exist in ``bvh`` (the one mapping most joints wins)."""
    names = set(bvh.names)
    fitting = [m for m in maps if set(m.joints.values()) <= names]
    if not fitting:
        closest = max(maps, key=lambda m: len(set(m.joints.values()) & names))
        absent = sorted(set(closest.joints.values()) - names)
        raise BvhError(
            bvh.path,
            f"unknown skeleton: no skeleton map fits its joints; closest is {closest.name!r}, "
            f"which needs {absent[:6]}; give a map for it with --map FILE.toml",
        )
    return max(fitting, key=lambda m: len(m.joints))


def check_map(bvh: Bvh, smap: SkeletonMap) -> None:
    for canon, src in smap.joints.items():
        if src not in bvh.names:
            raise BvhError(bvh.path, f"unknown joint name {src!r} (skeleton map {smap.name!r} maps {canon} to it)")


# Canonical aim targets per joint (first available wins) and the body axis used as secondary.
_AIMS = {
    "Hips": ("Spine", "Chest", "Neck"),
    "Spine": ("Chest", "Neck"),
    "Chest": ("Neck", "Head"),
    "Neck": ("Head",),
    "Shoulder_L": ("UpperArm_L",),
    "UpperArm_L": ("LowerArm_L",),
    "LowerArm_L": ("Hand_L",),
    "Shoulder_R": ("UpperArm_R",),
    "UpperArm_R": ("LowerArm_R",),
    "LowerArm_R": ("Hand_R",),
    "UpperLeg_L": ("LowerLeg_L",),
    "LowerLeg_L": ("Foot_L",),
    "Foot_L": ("Toes_L", "Toes_L_end"),
    "UpperLeg_R": ("LowerLeg_R",),
    "LowerLeg_R": ("Foot_R",),
    "Foot_R": ("Toes_R", "Toes_R_end"),
}
_AXIS = {
    "Hips": "hips",
    "Spine": "hips",
    "Chest": "shoulders",
    "Neck": "shoulders",
    "Shoulder_L": "up",
    "Shoulder_R": "up",
    "UpperArm_L": "arm_L",
    "LowerArm_L": "arm_L",
    "UpperArm_R": "arm_R",
    "LowerArm_R": "arm_R",
    "UpperLeg_L": "leg_L",
    "LowerLeg_L": "leg_L",
    "Foot_L": "leg_L",
    "UpperLeg_R": "leg_R",
    "LowerLeg_R": "leg_R",
    "Foot_R": "leg_R",
}
# Rest directions of the body axes in the canonical T-pose (elbows bend forward, knees back).
_AXIS_REST = {
    "hips": (1, 0, 0),
    "shoulders": (1, 0, 0),
    "up": (0, 1, 0),
    "arm_L": (0, -1, 0),
    "arm_R": (0, 1, 0),
    "leg_L": (1, 0, 0),
    "leg_R": (1, 0, 0),
}
# Joints the source may lack: filled between two neighbours (global slerp) or copying one.
_FILL = {
    "Spine": ("Hips", "Chest"),
    "Neck": ("Chest", "Head"),
    "Chest": ("Spine", "Neck"),
    "Shoulder_L": ("Chest",),
    "Shoulder_R": ("Chest",),
    "Toes_L": ("Foot_L",),
    "Toes_R": ("Foot_R",),
    "Hand_L": ("LowerArm_L",),
    "Hand_R": ("LowerArm_R",),
    "Head": ("Neck",),
}
# Joints whose source frame continues its parent's in every known rest pose: copy the parent's calibration.
_CONTINUES = ("Head", "Hand_L", "Hand_R", "Toes_L", "Toes_R")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _canonical_points() -> dict[str, np.ndarray]:
    rest = rest_positions()
    pts = {n: rest[i] for i, n in enumerate(CANONICAL.names)}
    for leaf, off in END_OFFSETS.items():
        pts[f"{leaf}_end"] = pts[leaf] + off
    return pts


def _source_points(bvh: Bvh, smap: SkeletonMap, gpos: np.ndarray, grot: np.ndarray) -> dict[str, np.ndarray]:
    """Positions (T, 3) of the canonical joints and leaf end points, read off the source."""
    idx = {c: bvh.names.index(s) for c, s in smap.joints.items()}
    pts = {c: gpos[:, i] for c, i in idx.items()}
    mapped_src = set(idx.values())
    for leaf in END_OFFSETS:
        chain = [leaf] + (
            [CANONICAL.names[CANONICAL.parents[CANONICAL.index(leaf)]]] if leaf.startswith(("Toes", "Head")) else []
        )
        owner = next((c for c in chain if c in idx), None)
        if owner is None:
            continue
        j = idx[owner]
        end = bvh.end_sites.get(j)
        if end is not None and np.linalg.norm(end) > 1e-6:
            pts[f"{leaf}_end"] = gpos[:, j] + quat.rotate(grot[:, j], np.broadcast_to(end, gpos[:, j].shape))
            continue
        kids = [k for k, p in enumerate(bvh.parents) if p == j and k not in mapped_src]
        if kids:
            pts[f"{leaf}_end"] = gpos[:, kids[0]]
    return pts


def _axis(kind: str, p: dict[str, np.ndarray]) -> np.ndarray:
    if kind == "hips":
        return _unit(p["UpperLeg_L"] - p["UpperLeg_R"])
    if kind == "shoulders":
        return _unit(p["UpperArm_L"] - p["UpperArm_R"])
    if kind == "up":
        top = p.get("Neck", p.get("Head"))
        return _unit(top - p.get("Chest", p.get("Spine")))
    side = kind[-1]
    if kind.startswith("arm"):
        a, b, c = p[f"UpperArm_{side}"], p[f"LowerArm_{side}"], p.get(f"Hand_{side}", p.get(f"Hand_{side}_end"))
    else:
        a, b, c = p[f"UpperLeg_{side}"], p[f"LowerLeg_{side}"], p[f"Foot_{side}"]
    return np.cross(_unit(b - a), _unit(c - b))


def calibrate(bvh: Bvh, smap: SkeletonMap, grot: np.ndarray, gpos: np.ndarray) -> dict[str, np.ndarray]:
    """Per canonical joint, the constant C_j with G_can_j = G_src_j * C_j (see module docstring)."""
    idx = {c: bvh.names.index(s) for c, s in smap.joints.items()}
    src = _source_points(bvh, smap, gpos, grot)
    canon = _canonical_points()
    calib: dict[str, np.ndarray] = {}
    for name in CANONICAL.names:
        if name not in idx or name in _CONTINUES:
            continue
        g = grot[:, idx[name]]
        target = next(
            (t for t in _AIMS[name] if t in src and np.linalg.norm(src[t] - src[name], axis=-1).max() > 1e-6), None
        )
        if target is None:
            continue
        primary = src[target] - src[name]
        rest_primary = canon[target] - canon[name]
        secondary = _axis(_AXIS[name], src)
        perp = secondary - _unit(primary) * np.sum(secondary * _unit(primary), axis=-1, keepdims=True)
        weight = np.linalg.norm(perp, axis=-1)
        if weight.max() > 0.2:
            posed = quat.from_frame(primary, secondary, rest_primary, np.array(_AXIS_REST[_AXIS[name]], float))
            delta = quat.mul(quat.inv(g), posed)
            calib[name] = quat.average(delta, weight**2)
        else:  # never bent or degenerate: align the bone direction only
            local_dir = quat.rotate(quat.inv(g), primary).mean(axis=0)
            calib[name] = ik.swing_between(rest_primary, local_dir)
    for name in CANONICAL.names:  # leaves continuing their parent, and joints without an aim target
        if name in idx and name not in calib:
            j = CANONICAL.index(name)
            while j >= 0 and CANONICAL.names[j] not in calib:
                j = CANONICAL.parents[j]
            if j < 0:
                raise BvhError(bvh.path, f"cannot calibrate {name}: no mapped ancestor with a bone to aim")
            calib[name] = calib[CANONICAL.names[j]]
    return calib


def _leg_length(points: dict[str, np.ndarray]) -> float:
    legs = [
        np.linalg.norm(points[f"LowerLeg_{s}"] - points[f"UpperLeg_{s}"], axis=-1)
        + np.linalg.norm(points[f"Foot_{s}"] - points[f"LowerLeg_{s}"], axis=-1)
        for s in "LR"
    ]
    return float(np.median(np.concatenate(legs)))


def place_on_ground(gpos: np.ndarray) -> float:
    """Height to subtract so the clip's lowest support points sit on y = 0 (2nd percentile over frames)."""
    radius = np.full(len(CANONICAL.names), 0.05)
    for side in "LR":
        radius[CANONICAL.index(f"Toes_{side}")] = TOE_HEIGHT
        radius[CANONICAL.index(f"Foot_{side}")] = (
            rest_positions()[CANONICAL.index("Foot_L"), 1] - rest_positions()[CANONICAL.index("Toes_L"), 1] + TOE_HEIGHT
        )
    lowest = np.min(gpos[..., 1] - radius, axis=-1)
    return float(np.percentile(lowest, 2))


def retarget(bvh: Bvh, smap: SkeletonMap, clip_name: str | None = None, source: str = "") -> Motion:
    """The clip ``bvh`` on the canonical skeleton, at the file's frame rate, standing on y = 0."""
    check_map(bvh, smap)
    lrot, lpos = bvh.local_transforms()
    grot, gpos = fk(tuple(bvh.parents), lpos, lrot, lpos[:, 0])
    calib = calibrate(bvh, smap, grot, gpos)
    idx = {c: bvh.names.index(s) for c, s in smap.joints.items()}
    t = bvh.frames
    g = np.zeros((t, len(CANONICAL.names), 4))
    done = set()
    for name, c in calib.items():
        g[:, CANONICAL.index(name)] = quat.mul(grot[:, idx[name]], c)
        done.add(name)
    for _ in range(3):  # fills may depend on other fills (Chest from Spine and Neck)
        for name, ref in _FILL.items():
            if name in done or not all(r in done for r in ref):
                continue
            a = g[:, CANONICAL.index(ref[0])]
            g[:, CANONICAL.index(name)] = a if len(ref) == 1 else quat.slerp(a, g[:, CANONICAL.index(ref[1])], 0.5)
            done.add(name)
    missing = [n for n in CANONICAL.names if n not in done]
    if missing:
        raise BvhError(bvh.path, f"skeleton map {smap.name!r} leaves {missing} unfilled")
    rest_lrot = quat.identity(lrot.shape[1:-1])
    _, rest_src = fk(tuple(bvh.parents), bvh.offsets, rest_lrot, np.zeros(3))
    src_rest_pts = {c: rest_src[i][None] for c, i in idx.items()}
    canon = _canonical_points()
    scale = _leg_length({k: v[None] for k, v in canon.items()}) / max(_leg_length(src_rest_pts), 1e-9)
    local = quat.unroll(local_from_global(CANONICAL.parents, quat.normalize(g)), axis=0)
    hips = gpos[:, idx["Hips"]] * scale
    _, cpos = fk(CANONICAL.parents, CANONICAL.offsets, local, hips)
    hips[:, 1] -= place_on_ground(cpos)
    return Motion(
        clip_name or Path(bvh.path).stem,
        local,
        hips,
        fps=bvh.fps,
        source=source,
        path=bvh.path,
        info={"map": smap.name, "scale": scale},
    )
