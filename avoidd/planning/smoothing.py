"""Shorter, gentler paths from a planner's raw one; every new segment is re-checked.

Both steps only ever shorten the path (a chord is never longer than the corner it replaces),
so smoothing cannot turn a path into a longer one, and a segment that fails its motion check
is simply not taken, so the result stays valid. Repeated corner cutting converges to a
quadratic B-spline (Chaikin): turns the follower can fly without stopping.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from avoidd.geometry import NED

MotionCheck = Callable[[NED, NED], bool]

# Corners that turn less than this are left alone: cutting them gains nothing.
_MIN_TURN_RAD = math.radians(10.0)


def _ned(p: np.ndarray | Sequence[float]) -> NED:
    return (float(p[0]), float(p[1]), float(p[2]))


def shortcut(points: Sequence[NED], motion_valid: MotionCheck) -> list[NED]:
    """From each kept vertex, jump to the farthest later vertex in straight sight."""
    pts = [_ned(p) for p in points]
    if len(pts) <= 2:
        return pts
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not motion_valid(pts[i], pts[j]):
            j -= 1
        out.append(pts[j])
        i = j
    return out


def _turn(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    u, v = b - a, c - b
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-9 or nv < 1e-9:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(u @ v) / (nu * nv))))


def cut_corners(points: Sequence[NED], motion_valid: MotionCheck, fraction: float = 0.25,
                rounds: int = 2) -> list[NED]:
    """Chaikin corner cutting: each corner becomes a chord between the points `fraction`
    of the way along its two legs, where that chord is valid (the rest of both legs lies
    on the old path)."""
    pts = [np.asarray(p, float) for p in points]
    for _ in range(rounds):
        if len(pts) <= 2:
            break
        out = [pts[0]]
        changed = False
        for k in range(1, len(pts) - 1):
            a, b, c = out[-1], pts[k], pts[k + 1]
            if _turn(a, b, c) < _MIN_TURN_RAD:
                out.append(b)
                continue
            q1, q2 = b + fraction * (pts[k - 1] - b), b + fraction * (c - b)
            if (motion_valid(_ned(a), _ned(q1)) and motion_valid(_ned(q1), _ned(q2))
                    and motion_valid(_ned(q2), _ned(c))):
                out += [q1, q2]
                changed = True
            else:
                out.append(b)
        out.append(pts[-1])
        pts = out
        if not changed:
            break
    return [_ned(p) for p in pts]


def smooth(points: Sequence[NED], motion_valid: MotionCheck) -> list[NED]:
    """Shortcut, then cut the corners that are left."""
    return cut_corners(shortcut(points, motion_valid), motion_valid)
