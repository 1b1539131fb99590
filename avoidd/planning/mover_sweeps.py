"""What the vehicle does about what moves: it yields to it, and steps out of its way.

A tracked mover (avoidd.mapping.movers) will sweep a box along its velocity over the next
seconds. Planning around that sweep as if it were a wall makes the dodge chase the sweep's
front, which moves on with the mover, so a path goes the way a person walks, in front of
them. Instead a path is planned on the static map and the sweep only decides how far along
it the vehicle may fly: it stops short of where the path enters a sweep (the speed cap that
stops it short of unseen space does this), and goes on when the mover has passed, which is
passing behind it. A path may leave a sweep it starts in (the way out is never blocked). A
vehicle inside a sweep whose path does not soon leave it (someone coming at it, or turning
toward it) steps out sideways to the nearest point outside every sweep that the static map
allows: across a sweep drawn along the mover's motion is the shortest way out.

The sweeps are grown by the vehicle's own horizontal radius and half height, so a point is
checked, not a box. Sans-I/O: swept boxes and a collision world in, arc lengths and points
out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from avoidd.geometry import NED
from avoidd.mapping.movers import SweptBox
from avoidd.planning.collision import CollisionWorld

_STEP_M = 0.1  # along a path, samples this far apart
# Stepping out: rings this far from the vehicle at most, in this many directions, and this
# much farther out of every sweep than its edge.
_ESCAPE_RADII_M = tuple(np.round(np.arange(0.3, 3.01, 0.15), 2))
_ESCAPE_DIRECTIONS = 24
_ESCAPE_SPARE_M = 0.15
_ESCAPE_BEYOND_S = 3.0


class Sweeps:
    """The movers' swept boxes grown by the vehicle: `radius_m` across, `half_height_m`
    up and down."""

    def __init__(self, boxes: Sequence[SweptBox], radius_m: float,
                 half_height_m: float) -> None:
        self.boxes = list(boxes)
        self.radius_m = radius_m
        self.half_height_m = half_height_m

    def __bool__(self) -> bool:
        return bool(self.boxes)

    def inside(self, points: np.ndarray, spare_m: float = 0.0) -> np.ndarray:
        """Per (N, 3) NED point: the vehicle there overlaps some mover's sweep (grown by
        `spare_m` more)."""
        p = np.asarray(points, float).reshape(-1, 3)
        hit = np.zeros(len(p), bool)
        grow = self.radius_m + spare_m
        for b in self.boxes:
            top, bottom = b.down_m
            level = (p[:, 2] > top - self.half_height_m - spare_m) & \
                (p[:, 2] < bottom + self.half_height_m + spare_m)
            if not level.any():
                continue
            xy = p[level, None, :2]
            within = np.all((xy > b.lo[None] - grow) & (xy < b.hi[None] + grow), axis=2)
            hit[np.flatnonzero(level)] |= within.any(axis=1)
        return hit

    def first_entry_m(self, points: Sequence[NED], max_m: float = math.inf) -> float | None:
        """Arc length along the polyline where it first enters a sweep, within `max_m`, or
        None; a run inside at its very start is the way out, not an entry."""
        s, inside = self._along(points, max_m)
        if not len(s):
            return None
        out = np.flatnonzero(~inside)
        if not len(out):
            return None
        later = np.flatnonzero(inside[out[0]:])
        return float(s[out[0] + later[0]]) if len(later) else None

    def touches(self, points: Sequence[NED], max_m: float = math.inf) -> bool:
        """Some point of the polyline within `max_m` of its start is inside a sweep."""
        return bool(self._along(points, max_m)[1].any())

    def leaves_within(self, points: Sequence[NED], within_m: float) -> bool:
        """The polyline, starting inside a sweep, is outside every sweep within `within_m`."""
        s, inside = self._along(points, within_m)
        return bool(len(s)) and bool((~inside).any())

    def escape(self, here: NED, world: CollisionWorld) -> NED | None:
        """The nearest point outside every sweep, and outside where each mover goes on past
        the horizon (`_ESCAPE_BEYOND_S`: a step out in front of a mover is a step it walks
        into), that the vehicle can step to straight from `here` on the static map: where
        the map says valid, or failing that where it knows nothing occupied (beside the
        vehicle the camera never looked, and a mover's way is known to be worse than space
        merely unseen). Of the nearest, the one farthest from the movers. None when there
        is none."""
        h = np.asarray(here, float).reshape(3)
        a = np.linspace(0.0, 2 * math.pi, _ESCAPE_DIRECTIONS, endpoint=False)
        ring = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
        onward = Sweeps([_onward(b, _ESCAPE_BEYOND_S) for b in self.boxes], self.radius_m,
                        self.half_height_m)
        centres = np.array([(b.lo[0] + b.hi[0]) / 2 for b in self.boxes]).reshape(-1, 2)
        for strict in (True, False):
            for radius in _ESCAPE_RADII_M:
                candidates = h + ring * radius
                ok = ~onward.inside(candidates, _ESCAPE_SPARE_M)
                if ok.any():
                    ok[ok] = world.valid(candidates[ok]) if strict \
                        else ~world.occupied(candidates[ok])
                ok &= np.array([bool(k) and self._clear_step(h, c, world, strict)
                                for k, c in zip(ok, candidates)])
                if not ok.any():
                    continue
                room = np.min(np.linalg.norm(candidates[:, None, :2] - centres[None], axis=2),
                              axis=1) if len(centres) else np.zeros(len(candidates))
                x, y, z = candidates[np.flatnonzero(ok)[np.argmax(room[ok])]]
                return (float(x), float(y), float(z))
        return None

    @staticmethod
    def _clear_step(a: np.ndarray, b: np.ndarray, world: CollisionWorld, strict: bool) -> bool:
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / world.check_step_m))
        t = np.arange(1, n + 1) / n
        samples = a + t[:, None] * (b - a)
        return bool(world.valid(samples).all() if strict else not world.occupied(samples).any())

    def _along(self, points: Sequence[NED], max_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples every _STEP_M of the polyline up to `max_m`: arc lengths, inside a sweep."""
        p = np.asarray(points, float).reshape(-1, 3)
        if len(p) < 2:
            s = np.zeros(len(p))
            return s, self.inside(p)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        ends = np.concatenate([[0.0], np.cumsum(seg)])
        total = min(float(ends[-1]), max_m)
        s = np.append(np.arange(0.0, total, _STEP_M), total)
        k = np.clip(np.searchsorted(ends, s, side="right") - 1, 0, len(seg) - 1)
        u = np.where(seg[k] > 0, (s - ends[k]) / np.where(seg[k] > 0, seg[k], 1.0), 0.0)
        samples = p[k] + u[:, None] * (p[k + 1] - p[k])
        return s, self.inside(samples)


def _onward(b: SweptBox, seconds: float) -> SweptBox:
    """`b` with its last box carried on along the mover's velocity for `seconds` more."""
    speed = float(np.hypot(*b.velocity_m_s))
    n = max(1, math.ceil(speed * seconds / _STEP_M))
    shift = b.velocity_m_s[None, :] * (seconds * np.arange(1, n + 1)[:, None] / n)
    return SweptBox(b.track_id, np.vstack([b.lo, b.lo[-1] + shift]),
                    np.vstack([b.hi, b.hi[-1] + shift]), b.down_m, b.velocity_m_s)
