"""Debug geometry (lines and points in world space) collected per frame and drawn by the renderer."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Color = tuple[float, float, float] | tuple[float, float, float, float]


def _rgba(c: Color) -> tuple[float, float, float, float]:
    return (c[0], c[1], c[2], c[3] if len(c) > 3 else 1.0)


@dataclass
class DebugLines:
    """Line segments and points; colours are sRGB(A). ``on_top`` draws them without depth test."""

    on_top: bool = False
    point_size: float = 6.0
    segments: list[tuple[np.ndarray, tuple]] = field(default_factory=list)  # ((N, 2, 3), rgba)
    points: list[tuple[np.ndarray, tuple]] = field(default_factory=list)  # ((N, 3), rgba)

    def clear(self) -> None:
        self.segments.clear()
        self.points.clear()

    def line(self, a: np.ndarray, b: np.ndarray, color: Color = (1, 1, 0)) -> None:
        self.segments.append((np.stack([np.asarray(a, float), np.asarray(b, float)])[None], _rgba(color)))

    def polyline(self, pts: np.ndarray, color: Color = (1, 1, 0)) -> None:
        p = np.asarray(pts, float)
        if len(p) >= 2:
            self.segments.append((np.stack([p[:-1], p[1:]], axis=1), _rgba(color)))

    def point(self, pts: np.ndarray, color: Color = (1, 1, 1)) -> None:
        self.points.append((np.asarray(pts, float).reshape(-1, 3), _rgba(color)))

    def circle(
        self, center: np.ndarray, normal: np.ndarray, radius: float, color: Color = (1, 1, 0), n: int = 24
    ) -> None:
        u, v = _basis(np.asarray(normal, float))
        t = np.linspace(0, 2 * np.pi, n + 1)
        self.polyline(np.asarray(center, float) + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v), color)

    def capsule(self, a: np.ndarray, b: np.ndarray, radius: float, color: Color = (0, 1, 0), n: int = 16) -> None:
        """Wireframe capsule: end circles, four side lines and half-circle arcs over each cap."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        axis = b - a
        length = np.linalg.norm(axis)
        w = axis / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
        u, v = _basis(w)
        for c in (a, b):
            self.circle(c, w, radius, color, n)
        for d in (u, v, -u, -v):
            self.line(a + radius * d, b + radius * d, color)
        t = np.linspace(0, np.pi, n // 2 + 1)
        for d in (u, v):
            self.polyline(b + radius * (np.cos(t)[:, None] * d + np.sin(t)[:, None] * w), color)
            self.polyline(a + radius * (np.cos(t)[:, None] * d - np.sin(t)[:, None] * w), color)

    def vertex_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Interleaved float32 (N, 7) line vertices (xyz rgba) and point vertices."""

        def pack(items: list[tuple[np.ndarray, tuple]]) -> np.ndarray:
            if not items:
                return np.zeros((0, 7), np.float32)
            rows = [
                np.concatenate([p.reshape(-1, 3), np.broadcast_to(c, (p.reshape(-1, 3).shape[0], 4))], axis=1)
                for p, c in items
            ]
            return np.concatenate(rows).astype(np.float32)

        return pack(self.segments), pack(self.points)


def _basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, ref)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)
