"""Side-by-side renders of imported clips on the canonical mannequin, to check a retargeting by eye."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fightdemo import quat
from fightdemo.features import extract_root
from fightdemo.mocap.library import import_file
from fightdemo.mocap.retarget import load_map
from fightdemo.skeleton import CANONICAL

COLORS = ((0.80, 0.20, 0.16), (0.16, 0.34, 0.85), (0.20, 0.62, 0.25), (0.85, 0.62, 0.12), (0.55, 0.25, 0.70))
SPACING = 2.0  # metres between the previewed characters
WIND_UP = 20  # frames before the peak whose facing orients the preview
KICK_RISE = 0.6  # a foot this high above the floor makes the clip's peak a kick


def peak_frame(gpos: np.ndarray) -> int:
    """The frame where a foot is highest (a kick), or else where a hand is highest above the hips (a strike)."""
    feet = gpos[:, [CANONICAL.index("Foot_L"), CANONICAL.index("Foot_R")], 1].max(axis=1)
    if feet.max() > KICK_RISE:
        return int(np.argmax(feet))
    hands = gpos[:, [CANONICAL.index("Hand_L"), CANONICAL.index("Hand_R")], 1] - gpos[:, :1, 1]
    return int(np.argmax(hands.max(axis=1)))


def preview_poses(paths: list[str | Path], frame: int | None = None, map_path: str | None = None):
    """FighterPoses of each clip at ``frame`` (default: its peak), side by side, each turned so that its
    facing 20 frames earlier points to +X (the image's right)."""
    from fightdemo.render.pose import FighterPose

    smap = load_map(map_path) if map_path else None
    poses, labels = [], []
    for k, p in enumerate(paths):
        m = import_file(p, smap)
        grot, gpos = m.global_transforms()
        f = min(frame, m.frames - 1) if frame is not None else peak_frame(gpos)
        root = extract_root(gpos)
        ref = max(f - WIND_UP, 0)  # the stance before the strike: a kick turns the hips
        to_local = quat.mul(quat.from_yaw(np.pi / 2), quat.inv(root.rot[ref]))  # face +X
        pos = quat.rotate(to_local, gpos[f] - root.pos[ref]) + np.array([k * SPACING, 0.0, 0.0])
        rot = quat.mul(np.broadcast_to(to_local, grot[f].shape), grot[f])
        poses.append(FighterPose(rot, pos, COLORS[k % len(COLORS)]))
        labels.append(f"{Path(p).name} frame {f}")
    return poses, labels


def render_preview(
    paths: list[str | Path],
    out: str | Path,
    frame: int | None = None,
    map_path: str | None = None,
    size: tuple[int, int] = (1280, 720),
) -> list[str]:
    """Write a PNG of the clips side by side (first on the left); returns one label per clip."""
    from fightdemo.render.camera import Camera
    from fightdemo.render.offscreen import render_frames, save_png

    poses, labels = preview_poses(paths, frame, map_path)
    image = next(render_frames([poses], size=size, camera=Camera(yaw=0.3, pitch=0.12)))
    save_png(out, image)
    return labels
