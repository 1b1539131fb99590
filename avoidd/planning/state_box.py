"""The box the planner samples in, and where to aim when the goal lies beyond it.

A bounded box keeps sampling dense where the map is (the thesis's 20 x 20 x 4 m). A goal
outside it is replaced by an intermediate goal on its edge; the vehicle replans from there
as it flies, so the far part of the leg is planned once the camera has seen it.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.geometry import NED
from avoidd.planning.collision import Bounds
from avoidd.planning.settings import PlannerSettings

# The start keeps at least this far from the faces of the box (at most a quarter of it).
_START_MARGIN_M = 1.0


def _fit(lo: float, hi: float, allowed_lo: float | None,
         allowed_hi: float | None) -> tuple[float, float]:
    """[lo, hi] moved inside the allowed interval, then cut to it if still too big."""
    if allowed_lo is not None and lo < allowed_lo:
        lo, hi = allowed_lo, hi + (allowed_lo - lo)
    if allowed_hi is not None and hi > allowed_hi:
        lo, hi = lo - (hi - allowed_hi), allowed_hi
    if allowed_lo is not None:
        lo = max(lo, allowed_lo)
    return lo, max(lo, hi)


def state_box(start: NED, goal: NED, settings: PlannerSettings) -> Bounds:
    """`state_box_m` around the start and goal: centred on their midpoint along each axis
    where both fit, else placed with the start near one face and reaching toward the goal;
    then kept within the altitude limits and the fence (moved first, cut if too big)."""
    s, g = np.asarray(start, float), np.asarray(goal, float)
    size = np.asarray(settings.state_box_m, float)
    half = size / 2
    margin = np.minimum(_START_MARGIN_M, size / 4)
    d = g - s
    fits = np.abs(d) <= size - 2 * margin
    center = np.where(fits, (s + g) / 2, s + np.sign(d) * (half - margin))
    lo, hi = center - half, center + half
    r = settings.fence_radius_m
    limits = [(-r, r) if r is not None else (None, None)] * 2
    limits.append((settings.min_down_m, settings.max_down_m))
    for axis, (a, b) in enumerate(limits):
        lo[axis], hi[axis] = _fit(lo[axis], hi[axis], a, b)
    return Bounds(lo, hi, fence_radius_m=r)


def _exit_t(s: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            fence_m: float | None) -> float:
    """Largest t in [0, 1] with s + t d still inside the box (and fence); s is inside."""
    t = 1.0
    for axis in range(3):
        if d[axis] > 0:
            t = min(t, (hi[axis] - s[axis]) / d[axis])
        elif d[axis] < 0:
            t = min(t, (lo[axis] - s[axis]) / d[axis])
    if fence_m is not None:
        a = d[0] ** 2 + d[1] ** 2
        b = s[0] * d[0] + s[1] * d[1]
        c = s[0] ** 2 + s[1] ** 2 - fence_m ** 2
        if a > 0:
            t = min(t, (-b + math.sqrt(max(b * b - a * c, 0.0))) / a)
    return max(t, 0.0)


def intermediate_goal(start: NED, goal: NED, bounds: Bounds,
                      margin_m: tuple[float, float, float] = (0.6, 0.6, 0.25)) -> NED:
    """The goal if it lies inside `bounds` shrunk by `margin_m` (pass the box's half
    extents), else where the start-goal line leaves the shrunk bounds. A start outside them
    aims at the goal clipped into them instead."""
    s, g = np.asarray(start, float), np.asarray(goal, float)
    m = np.minimum(np.asarray(margin_m, float), (bounds.hi - bounds.lo) / 2)
    lo, hi = bounds.lo + m, bounds.hi - m
    fence = bounds.fence_radius_m
    fence_in = None if fence is None else max(fence - max(m[0], m[1]), 0.0)
    shrunk = Bounds(lo, hi, fence_radius_m=fence_in)
    if shrunk.contains(g)[0]:
        return tuple(float(v) for v in g)
    if shrunk.contains(s)[0]:
        p = s + _exit_t(s, g - s, lo, hi, fence_in) * (g - s)
    else:
        p = np.clip(g, lo, hi)
        if fence_in is not None and math.hypot(p[0], p[1]) > fence_in:
            p[:2] *= fence_in / math.hypot(p[0], p[1])
    p = np.clip(p, lo, hi)
    return (float(p[0]), float(p[1]), float(p[2]))
