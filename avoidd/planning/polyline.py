"""Arc-length arithmetic on polylines: where a point projects onto a path, and what remains."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from avoidd.geometry import NED


def project(points: Sequence[NED], p: NED) -> tuple[float, float]:
    """(arc length of the closest point of the polyline to `p`, distance to it)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    q = np.asarray(p, float)
    if len(pts) == 1:
        return 0.0, float(np.linalg.norm(q - pts[0]))
    a, b = pts[:-1], pts[1:]
    d = b - a
    seg = np.linalg.norm(d, axis=1)
    t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(seg * seg, 1e-12), 0.0, 1.0)
    closest = a + d * t[:, None]
    dist = np.linalg.norm(closest - q, axis=1)
    i = int(np.argmin(dist))
    start = float(np.sum(seg[:i]))
    return start + float(t[i] * seg[i]), float(dist[i])


def point_at(points: Sequence[NED], s: float) -> NED:
    pts = np.asarray(points, float).reshape(-1, 3)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    for a, b, length in zip(pts[:-1], pts[1:], seg):
        if s <= length and length > 1e-12:
            return tuple(a + (b - a) * (s / length))
        s -= length
    return tuple(pts[-1])


def cut(points: Sequence[NED], s: float) -> list[NED]:
    """The polyline from arc length `s` to its end."""
    pts = [tuple(map(float, p)) for p in points]
    walked = 0.0
    for i, (a, b) in enumerate(zip(pts, pts[1:])):
        length = float(np.linalg.norm(np.subtract(b, a)))
        if walked + length >= s:
            return [point_at((a, b), s - walked), *pts[i + 1:]]
        walked += length
    return [pts[-1]]


def length(points: Sequence[NED]) -> float:
    pts = np.asarray(points, float).reshape(-1, 3)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
