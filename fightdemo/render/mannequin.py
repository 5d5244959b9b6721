"""A skinned mannequin mesh generated from the canonical skeleton (no downloaded asset).

Each body part is a closed lathe (rings of an ellipse swept along a straight axis in the
rest pose, closed by ellipsoidal caps): torso + neck, head, nose, arms with mitten hands,
legs, feet. Skin weights blend smoothly across each joint along the part's axis, so the
mesh bends without tearing. Bind pose = the canonical rest pose (all global rotations
identity), so the inverse bind matrices are pure translations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo.skeleton import CANONICAL, Skeleton, mirror_indices, rest_positions

MAX_INFLUENCES = 4


@dataclass(frozen=True)
class Mesh:
    positions: np.ndarray  # (V, 3) float32, bind pose
    normals: np.ndarray  # (V, 3) float32
    joints: np.ndarray  # (V, 4) uint8 joint indices
    weights: np.ndarray  # (V, 4) float32, rows sum to 1
    indices: np.ndarray  # (T, 3) uint32, counter-clockwise seen from outside

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_triangles(self) -> int:
        return len(self.indices)


@dataclass(frozen=True)
class MannequinParams:
    segments: int = 20  # vertices around each ring
    ring_step: float = 0.03  # metres between rings along a part
    cap_rings: int = 5  # rings in each end cap


# A part: stations (s, ra, rb, dv) along its axis = distance, radius along u, radius along v,
# centre offset along v; cap lengths at the start and end (metres).
_Station = tuple[float, float, float, float]


@dataclass(frozen=True)
class _Part:
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]
    u: tuple[float, float, float]  # (u, v, axis) right-handed
    stations: tuple[_Station, ...]
    caps: tuple[float, float]
    chain: tuple[str, ...]  # joints along the axis: segment k belongs to chain[k]
    bounds: tuple[float, ...]  # axial position where chain[k+1] takes over
    blends: tuple[float, ...]  # half width of each blend


def _left_parts(rest: dict[str, np.ndarray]) -> tuple[list[_Part], list[_Part]]:
    """(central parts, left-side parts); the right side is the mirror of the left."""
    hips, head = rest["Hips"], rest["Head"]
    arm, leg, foot = rest["UpperArm_L"], rest["UpperLeg_L"], rest["Foot_L"]
    rel = lambda name, base, k: float(rest[name][k] - base[k])  # noqa: E731
    torso = _Part(
        origin=tuple(hips),
        axis=(0, 1, 0),
        u=(1, 0, 0),
        stations=(
            (-0.10, 0.140, 0.095, 0.0),
            (-0.03, 0.165, 0.108, 0.0),
            (0.05, 0.155, 0.104, 0.0),
            (0.14, 0.130, 0.092, 0.0),
            (0.23, 0.140, 0.098, 0.0),
            (0.32, 0.160, 0.104, 0.0),
            (0.375, 0.150, 0.092, 0.0),
            (0.405, 0.100, 0.070, 0.0),
            (0.43, 0.055, 0.055, 0.0),
            (0.48, 0.047, 0.050, 0.0),
        ),
        caps=(0.045, 0.03),
        chain=("Hips", "Spine", "Chest", "Neck"),
        bounds=(rel("Spine", hips, 1), rel("Chest", hips, 1), rel("Neck", hips, 1)),
        blends=(0.05, 0.04, 0.04),
    )
    head_part = _Part(
        origin=(head[0], head[1], head[2] + 0.01),
        axis=(0, 1, 0),
        u=(1, 0, 0),
        stations=(
            (0.02, 0.050, 0.055, 0.0),
            (0.06, 0.074, 0.086, -0.005),
            (0.11, 0.088, 0.100, 0.0),
            (0.15, 0.086, 0.098, 0.0),
        ),
        caps=(0.025, 0.058),
        chain=("Neck", "Head"),
        bounds=(0.015,),
        blends=(0.025,),
    )
    nose = _Part(
        origin=(head[0], head[1] + 0.085, head[2] + 0.075),
        axis=(0, 0, 1),
        u=(1, 0, 0),
        stations=((0.0, 0.016, 0.022, 0.0), (0.03, 0.014, 0.018, 0.0)),
        caps=(0.01, 0.015),
        chain=("Head",),
        bounds=(),
        blends=(),
    )
    ex = lambda name: rel(name, arm, 0)  # noqa: E731
    arm_part = _Part(
        origin=(0.0, arm[1], arm[2]),
        axis=(1, 0, 0),
        u=(0, 1, 0),
        stations=(
            (0.10, 0.052, 0.054, 0.0),
            (0.17, 0.058, 0.056, 0.0),
            (0.26, 0.047, 0.046, 0.0),
            (0.36, 0.039, 0.040, 0.0),
            (arm[0] + ex("LowerArm_L"), 0.036, 0.038, 0.0),
            (0.46, 0.040, 0.043, 0.0),
            (0.58, 0.029, 0.034, 0.0),
            (arm[0] + ex("Hand_L"), 0.025, 0.033, 0.0),
            (0.665, 0.024, 0.044, 0.0),
            (0.695, 0.021, 0.042, 0.0),
        ),
        caps=(0.03, 0.026),
        chain=("Chest", "Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L"),
        bounds=(0.085, float(arm[0]), arm[0] + ex("LowerArm_L"), arm[0] + ex("Hand_L")),
        blends=(0.03, 0.045, 0.05, 0.03),
    )
    knee = -rel("LowerLeg_L", leg, 1)
    ankle = -rel("Foot_L", leg, 1)
    leg_part = _Part(
        origin=tuple(leg),
        axis=(0, -1, 0),
        u=(1, 0, 0),
        stations=(
            (-0.05, 0.066, 0.074, 0.0),
            (0.05, 0.078, 0.086, 0.0),
            (0.20, 0.072, 0.076, 0.0),
            (knee - 0.04, 0.058, 0.060, 0.0),
            (knee, 0.055, 0.058, 0.0),
            (knee + 0.08, 0.058, 0.063, -0.006),
            (knee + 0.23, 0.045, 0.046, 0.0),
            (ankle - 0.04, 0.036, 0.038, 0.0),
            (ankle - 0.01, 0.035, 0.038, 0.0),
        ),
        caps=(0.03, 0.036),
        chain=("Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L"),
        bounds=(0.0, knee, ankle),
        blends=(0.06, 0.05, 0.03),
    )
    toes_z = rel("Toes_L", foot, 2)
    floor = float(rest["Toes_L"][1]) - 0.025 - foot[1]  # floor height relative to the ankle
    foot_part = _Part(
        origin=(foot[0], foot[1] + floor + 0.036, foot[2]),
        axis=(0, 0, 1),
        u=(1, 0, 0),
        stations=(
            (-0.035, 0.036, 0.034, 0.0),
            (0.02, 0.043, 0.037, 0.001),
            (toes_z - 0.015, 0.047, 0.030, -0.006),
            (toes_z + 0.035, 0.043, 0.021, -0.014),
        ),
        caps=(0.032, 0.025),
        chain=("Foot_L", "Toes_L"),
        bounds=(toes_z,),
        blends=(0.03,),
    )
    return [torso, head_part, nose], [arm_part, leg_part, foot_part]


def _hermite(s: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Catmull-Rom style cubic through (xs, ys) with zero end slopes."""
    m = np.zeros_like(ys)
    if len(xs) > 2:
        m[1:-1] = (ys[2:] - ys[:-2]) / (xs[2:] - xs[:-2])[:, None]
    k = np.clip(np.searchsorted(xs, s, side="right") - 1, 0, len(xs) - 2)
    h = (xs[k + 1] - xs[k])[:, None]
    t = ((s - xs[k])[:, None] / h).clip(0, 1)
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * ys[k]
        + (t3 - 2 * t2 + t) * h * m[k]
        + (-2 * t3 + 3 * t2) * ys[k + 1]
        + (t3 - t2) * h * m[k + 1]
    )


def _profile(part: _Part, params: MannequinParams) -> np.ndarray:
    """(n, 4) rings (s, ra, rb, dv); the first and last ring have zero radius (poles)."""
    st = np.array(part.stations, dtype=float)
    s0, s1 = st[0, 0], st[-1, 0]
    n = max(2, int(np.ceil((s1 - s0) / params.ring_step)) + 1)
    s = np.linspace(s0, s1, n)
    body = np.concatenate([s[:, None], _hermite(s, st[:, 0], st[:, 1:])], axis=1)
    phi = np.linspace(0, np.pi / 2, params.cap_rings + 1)[1:]
    start = np.stack(
        [s0 - part.caps[0] * np.sin(phi), st[0, 1] * np.cos(phi), st[0, 2] * np.cos(phi), np.full_like(phi, st[0, 3])],
        1,
    )
    end = np.stack(
        [
            s1 + part.caps[1] * np.sin(phi),
            st[-1, 1] * np.cos(phi),
            st[-1, 2] * np.cos(phi),
            np.full_like(phi, st[-1, 3]),
        ],
        1,
    )
    return np.concatenate([start[::-1], body, end])


def _lathe(part: _Part, params: MannequinParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (V, 3), triangles (T, 3) and axial coordinate (V,) of one closed part."""
    prof = _profile(part, params)
    a, u = np.array(part.axis, float), np.array(part.u, float)
    v = np.cross(a, u)
    seg = params.segments
    theta = 2 * np.pi * np.arange(seg) / seg
    rings = prof[1:-1]
    ring_pts = (
        np.array(part.origin)
        + rings[:, None, 0:1] * a
        + rings[:, None, 3:4] * v
        + rings[:, None, 1:2] * np.cos(theta)[None, :, None] * u
        + rings[:, None, 2:3] * np.sin(theta)[None, :, None] * v
    )
    poles = np.array(part.origin) + prof[[0, -1], 0:1] * a + prof[[0, -1], 3:4] * v
    pos = np.concatenate([poles[:1], ring_pts.reshape(-1, 3), poles[1:]])
    s = np.concatenate([prof[:1, 0], np.repeat(rings[:, 0], seg), prof[-1:, 0]])
    nr = len(rings)
    k = np.arange(seg)
    idx = lambda r, kk: 1 + r * seg + kk % seg  # noqa: E731
    tris = [np.stack([np.zeros(seg, int), idx(0, k + 1), idx(0, k)], 1)]
    for r in range(nr - 1):
        ia, ib, ic, id_ = idx(r, k), idx(r, k + 1), idx(r + 1, k + 1), idx(r + 1, k)
        tris += [np.stack([ia, ib, ic], 1), np.stack([ia, ic, id_], 1)]
    last = len(pos) - 1
    tris.append(np.stack([np.full(seg, last), idx(nr - 1, k), idx(nr - 1, k + 1)], 1))
    return pos, np.concatenate(tris), s


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _chain_weights(part: _Part, s: np.ndarray, skel: Skeleton) -> np.ndarray:
    """Dense (V, J) weights: segment k of the chain, ramped in and out over each bound's blend."""
    w = np.zeros((len(s), len(skel.names)))
    ramps = (
        [np.ones_like(s)]
        + [_smoothstep(b - d, b + d, s) for b, d in zip(part.bounds, part.blends, strict=True)]
        + [np.zeros_like(s)]
    )
    for k, name in enumerate(part.chain):
        w[:, skel.index(name)] += np.clip(ramps[k] - ramps[k + 1], 0.0, None)
    return w


def _torso_extra(pos: np.ndarray, w: np.ndarray, skel: Skeleton, rest: dict[str, np.ndarray]) -> np.ndarray:
    """Shoulder tops follow the clavicles; the lower pelvis partly follows the thighs."""
    x, y = pos[:, 0], pos[:, 1] - rest["Hips"][1]
    side_l = x > 0
    ws = _smoothstep(0.07, 0.15, np.abs(x)) * _smoothstep(0.27, 0.36, y)
    wl = 0.3 * _smoothstep(0.03, 0.10, np.abs(x)) * _smoothstep(0.0, -0.08, y)
    out = w * (1 - ws - wl)[:, None]
    for extra, left, right in ((ws, "Shoulder_L", "Shoulder_R"), (wl, "UpperLeg_L", "UpperLeg_R")):
        out[side_l, skel.index(left)] += extra[side_l]
        out[~side_l, skel.index(right)] += extra[~side_l]
    return out


def vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (V, 3) of a triangle mesh."""
    p = positions[indices]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n = np.zeros_like(positions, dtype=float)
    for c in range(3):
        np.add.at(n, indices[:, c], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _pack(dense: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top-4 joint indices (uint8) and renormalised weights (float32) from dense (V, J) weights."""
    order = np.argsort(-dense, axis=1)[:, :MAX_INFLUENCES]
    w = np.take_along_axis(dense, order, axis=1)
    w = np.where(w > 1e-4, w, 0.0)
    w /= w.sum(axis=1, keepdims=True)
    order = np.where(w > 0, order, order[:, :1])
    return order.astype(np.uint8), w.astype(np.float32)


def build_mannequin(skel: Skeleton = CANONICAL, params: MannequinParams | None = None) -> Mesh:
    """The mannequin mesh in the bind (rest) pose of ``skel`` (which must use the canonical joint names)."""
    params = params or MannequinParams()
    rest = dict(zip(skel.names, rest_positions(skel), strict=True))
    central, left = _left_parts(rest)
    mirror = mirror_indices(skel.names)
    pos_all, tri_all, w_all = [], [], []
    base = 0

    def add(pos: np.ndarray, tris: np.ndarray, w: np.ndarray) -> None:
        nonlocal base
        pos_all.append(pos)
        tri_all.append(tris + base)
        w_all.append(w)
        base += len(pos)

    for i, part in enumerate(central):
        pos, tris, s = _lathe(part, params)
        w = _chain_weights(part, s, skel)
        if i == 0:
            w = _torso_extra(pos, w, skel, rest)
        add(pos, tris, w)
    for part in left:
        pos, tris, s = _lathe(part, params)
        w = _chain_weights(part, s, skel)
        add(pos, tris, w)
        add(pos * np.array([-1.0, 1.0, 1.0]), tris[:, [0, 2, 1]], w[:, mirror])
    positions = np.concatenate(pos_all)
    indices = np.concatenate(tri_all).astype(np.uint32)
    joints, weights = _pack(np.concatenate(w_all))
    normals = vertex_normals(positions, indices)
    return Mesh(positions.astype(np.float32), normals.astype(np.float32), joints, weights, indices)


def inverse_bind_matrices(skel: Skeleton = CANONICAL) -> np.ndarray:
    """(J, 4, 4) inverse bind matrices: the rest pose has identity global rotations, so each is a translation."""
    inv = np.tile(np.eye(4), (len(skel.names), 1, 1))
    inv[:, :3, 3] = -rest_positions(skel)
    return inv
