"""An orbit camera that frames both fighters, and the matrices it needs."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Camera:
    target: tuple[float, float, float] = (0.0, 1.0, 0.0)
    yaw: float = 0.0  # radians; 0 = camera on +Z looking towards -Z, positive orbits towards +X
    pitch: float = 0.2  # radians above the horizontal
    distance: float = 5.0  # metres from the target
    zoom: float = 1.0  # user multiplier on the framed distance
    fov_y_deg: float = 40.0
    near: float = 0.05
    far: float = 200.0

    def eye(self) -> np.ndarray:
        return np.asarray(self.target, float) + self.distance * _back(self.yaw, self.pitch)

    def view(self) -> np.ndarray:
        return look_at(self.eye(), np.asarray(self.target, float))

    def projection(self, aspect: float) -> np.ndarray:
        return perspective(self.fov_y_deg, aspect, self.near, self.far)

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()


def _back(yaw: float, pitch: float) -> np.ndarray:
    """Unit vector from the target towards the eye."""
    return np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) right-handed view matrix (camera looks down its -Z)."""
    up = np.array([0.0, 1.0, 0.0]) if up is None else np.asarray(up, float)
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(f, np.array([0.0, 0.0, -1.0]))
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL perspective projection (clip z in [-w, w])."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0], m[1, 1], m[2, 2] = 2 / (right - left), 2 / (top - bottom), -2 / (far - near)
    m[:3, 3] = -(right + left) / (right - left), -(top + bottom) / (top - bottom), -(far + near) / (far - near)
    return m


def required_distance(
    camera: Camera, points: np.ndarray, aspect: float, margin: float = 1.1, pad: float = 0.3
) -> float:
    """Smallest distance from ``camera.target`` at which every point (padded by ``pad`` metres) is in view."""
    back = _back(camera.yaw, camera.pitch)
    right = np.cross(np.array([0.0, 1.0, 0.0]), back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    q = np.asarray(points, float).reshape(-1, 3) - np.asarray(camera.target, float)
    tan_v = np.tan(np.radians(camera.fov_y_deg) / 2)
    tan_h = tan_v * aspect
    depth = q @ back + pad
    need_h = depth + margin * (np.abs(q @ right) + pad) / tan_h
    need_v = depth + margin * (np.abs(q @ up) + pad) / tan_v
    return float(max(need_h.max(), need_v.max()))


def frame_fighters(
    camera: Camera,
    points: np.ndarray,
    aspect: float,
    dt: float | None = None,
    time_constant: float = 0.3,
    min_distance: float = 3.0,
    margin: float = 1.1,
) -> Camera:
    """Camera looking at the middle of ``points`` (all fighters' joints, (N, 3)) from far enough to see them all.

    Keeps yaw, pitch and zoom (user orbit controls). ``dt`` None snaps; otherwise target and distance follow
    smoothly with ``time_constant`` seconds, but the distance never drops below what keeps every point in view.
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    goal = (lo + hi) / 2
    goal[1] = max(goal[1], 0.6)
    alpha = 1.0 if dt is None else 1.0 - np.exp(-dt / time_constant)
    target = np.asarray(camera.target, float) + alpha * (goal - np.asarray(camera.target, float))
    cam = replace(camera, target=tuple(target))
    fit = required_distance(cam, pts, aspect, margin=1.0)
    want = max(required_distance(cam, pts, aspect, margin=margin), min_distance) * camera.zoom
    dist = camera.distance + alpha * (want - camera.distance)
    return replace(cam, distance=float(max(dist, fit)))


def orbit(camera: Camera, d_yaw: float = 0.0, d_pitch: float = 0.0, zoom_factor: float = 1.0) -> Camera:
    """Mouse/pad orbit and zoom; pitch kept between -5 and 80 degrees, zoom between 0.3 and 4."""
    pitch = float(np.clip(camera.pitch + d_pitch, np.radians(-5), np.radians(80)))
    return replace(
        camera, yaw=camera.yaw + d_yaw, pitch=pitch, zoom=float(np.clip(camera.zoom * zoom_factor, 0.3, 4.0))
    )


def side_on_yaw(a: np.ndarray, b: np.ndarray) -> float:
    """Yaw that looks at the line between two fighters from the side (fighting-game view)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    return float(np.arctan2(-d[2], d[0]))


def follow_side_on(
    camera: Camera, a: np.ndarray, b: np.ndarray, dt: float | None, time_constant: float = 1.0
) -> Camera:
    """Turn the camera's yaw smoothly towards the side-on view of fighters at ``a`` and ``b`` (whichever side it is
    nearer, so it never swings round when they swap places); ``dt`` None snaps."""
    want = side_on_yaw(a, b)
    d = np.angle(np.exp(1j * (want - camera.yaw)))
    if abs(d) > np.pi / 2:  # the other side of the line is nearer
        d = np.angle(np.exp(1j * (want + np.pi - camera.yaw)))
    if np.linalg.norm(np.asarray(b, float)[[0, 2]] - np.asarray(a, float)[[0, 2]]) < 0.3:
        return camera  # too close to say which way the line runs
    alpha = 1.0 if dt is None else 1.0 - np.exp(-dt / time_constant)
    return replace(camera, yaw=float(camera.yaw + alpha * d))


FIGHTER_PAD = 0.12  # metres around a fighter's joints that its body (limbs' thickness, head) fills


def fighter_boxes(fighters_positions: list[np.ndarray], pad: float = FIGHTER_PAD) -> np.ndarray:
    """(n, 2, 3) axis-aligned bounding boxes (min, max) of each fighter's joints, ``pad`` metres larger all round."""
    return np.stack([np.stack([p.min(axis=0) - pad, p.max(axis=0) + pad]) for p in map(np.asarray, fighters_positions)])


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(n * 8, 3) corners of (n, 2, 3) boxes."""
    b = np.asarray(boxes, float)
    ix = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.concatenate([bx[ix, [0, 1, 2]] for bx in b])


def fight_camera(
    camera: Camera,
    roots: np.ndarray,
    boxes: np.ndarray,
    aspect: float,
    dt: float | None = None,
    time_constant: float = 0.25,
    max_off: float = np.radians(7.0),
    margin: float = 1.15,
    min_distance: float = 3.0,
) -> Camera:
    """The fighting-game camera: looking perpendicular to the line between the two fighters' roots, both bounding
    boxes (``boxes`` (2, 2, 3)) in view with a margin, the distance following theirs.

    ``dt`` None snaps, with fighter 1 on the left (a round's start); otherwise the yaw turns smoothly towards the
    nearer side-on view (it never swings round when the fighters swap places) but never lags it by more than
    ``max_off`` radians. Pitch and the user's zoom are kept, so the designers' orbit and zoom still apply on top.
    """
    a, b = np.asarray(roots[0], float), np.asarray(roots[1], float)
    apart = float(np.hypot(*(b - a)[[0, 2]]))
    yaw = camera.yaw
    if apart >= 0.2:  # closer than that the line has no direction to speak of
        want = side_on_yaw(a, b)
        if dt is None:
            yaw = want
        else:
            d = float(np.angle(np.exp(1j * (want - yaw))))
            if abs(d) > np.pi / 2:  # the view from the other side is nearer
                d = float(np.angle(np.exp(1j * (want + np.pi - yaw))))
            alpha = 1.0 - np.exp(-dt / time_constant)
            d_left = d * (1.0 - alpha)
            yaw = float(yaw + d - np.clip(d_left, -max_off, max_off))
    cam = replace(camera, yaw=yaw)
    return frame_fighters(cam, box_corners(boxes), aspect, dt=dt, margin=margin, min_distance=min_distance)


def view_angle_error(camera: Camera, a: np.ndarray, b: np.ndarray) -> float:
    """Radians between the camera's horizontal viewing direction and the perpendicular of the line from a to b."""
    d = (np.asarray(b, float) - np.asarray(a, float))[[0, 2]]
    back = _back(camera.yaw, 0.0)[[0, 2]]
    c = abs(float(d @ back)) / max(float(np.linalg.norm(d)), 1e-9)
    return float(np.arcsin(min(c, 1.0)))


def in_view(camera: Camera, points: np.ndarray, aspect: float) -> np.ndarray:
    """(N, 2) normalised device coordinates of ``points`` (N, 3) (x right, y up, -1..1 on screen) for this camera."""
    p = np.concatenate([np.asarray(points, float).reshape(-1, 3), np.ones((len(points), 1))], axis=1)
    clip = p @ camera.view_projection(aspect).T
    return clip[:, :2] / clip[:, 3:4]
