"""A path's polyline with every interior corner replaced by a circular arc.

A reference that turns on the spot at a vertex jumps its velocity there, an unbounded
acceleration no autopilot can track. Each arc is tangent to both segments, uses at most half
of the shorter one (so arcs never overlap) and cuts the corner by at most `max_cut_m`, the
part of the planner's clearance margin the reference may spend. A turn too sharp for any arc
(a reversal) stays a vertex the reference reaches at rest.

Progress is addressed by the polyline's own arc length, the one the planner and the map
measure; the arc length along the rounded curve is what the speed profile runs on.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass

from avoidd.planning.base import NED

_MIN_RADIUS_M = 1e-3  # below this a corner is a stop and turn in place
_MIN_TURN_RAD = 1e-6
_ZERO: NED = (0.0, 0.0, 0.0)


def _add(a: NED, b: NED, k: float = 1.0) -> NED:
    return (a[0] + b[0] * k, a[1] + b[1] * k, a[2] + b[2] * k)


def _dot(a: NED, b: NED) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _unit(a: NED) -> NED:
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def corner_radius(turn_rad: float, shorter_segment_m: float, max_cut_m: float) -> float:
    """Radius of the arc rounding a corner that turns by `turn_rad` (0 = straight on): tangent
    within half the shorter segment and at most `max_cut_m` inside the vertex."""
    half = 0.5 * min(max(turn_rad, 0.0), math.pi)
    if half < 0.5 * _MIN_TURN_RAD:
        return math.inf
    by_segment = 0.5 * shorter_segment_m / math.tan(half) if half < math.pi / 2 else 0.0
    by_cut = max_cut_m * math.cos(half) / (1.0 - math.cos(half))
    return max(0.0, min(by_segment, by_cut))


@dataclass(frozen=True)
class Piece:
    """A line (`radius_m` None) or an arc of the rounded path; `origin` and `tangent` are at
    its start, `normal` points at the arc's centre. A radius of 0 is a turn in place."""

    poly_start: float
    poly_end: float
    curve_start: float
    curve_end: float
    origin: NED
    tangent: NED
    normal: NED = _ZERO
    radius_m: float | None = None


class RoundedPath:
    def __init__(self, points: Sequence[NED], max_cut_m: float) -> None:
        pts = [tuple(map(float, points[0]))]
        for p in points[1:]:
            if math.dist(p, pts[-1]) > 1e-9:
                pts.append(tuple(map(float, p)))
        lengths = [math.dist(a, b) for a, b in zip(pts, pts[1:])]
        dirs = [_unit(_add(b, a, -1.0)) for a, b in zip(pts, pts[1:])]
        self.start: NED = pts[0]  # type: ignore[assignment]
        self.end: NED = pts[-1]  # type: ignore[assignment]
        self.length_m = sum(lengths)
        self.pieces: list[Piece] = []
        # corners[j]: (radius, tangent length) at the vertex between segments j-1 and j.
        corners = [(math.inf, 0.0)]
        for j in range(1, len(dirs)):
            turn = math.acos(min(1.0, max(-1.0, _dot(dirs[j - 1], dirs[j]))))
            r = corner_radius(turn, min(lengths[j - 1], lengths[j]), max_cut_m)
            if r < _MIN_RADIUS_M:
                corners.append((0.0, 0.0))
            elif math.isinf(r):
                corners.append((math.inf, 0.0))
            else:
                corners.append((r, r * math.tan(turn / 2)))
        corners.append((math.inf, 0.0))
        walked = 0.0
        for i, (a, u, length) in enumerate(zip(pts, dirs, lengths)):
            self._line(_add(a, u, corners[i][1]), u, walked + corners[i][1],
                       walked + length - corners[i + 1][1])
            walked += length
            if i + 1 < len(dirs):
                self._arc(pts[i + 1], u, dirs[i + 1], walked, *corners[i + 1])
        self.curve_m = self.pieces[-1].curve_end if self.pieces else 0.0
        self._curve_starts = [p.curve_start for p in self.pieces]
        self._poly_starts = [p.poly_start for p in self.pieces]

    def _append(self, poly_start: float, poly_end: float, curve_len: float, origin: NED,
                tangent: NED, normal: NED = _ZERO, radius_m: float | None = None) -> None:
        start = self.pieces[-1].curve_end if self.pieces else 0.0
        self.pieces.append(Piece(poly_start, poly_end, start, start + curve_len, origin,
                                 tangent, normal, radius_m))

    def _line(self, origin: NED, u: NED, poly_start: float, poly_end: float) -> None:
        self._append(poly_start, poly_end, max(0.0, poly_end - poly_start), origin, u)

    def _arc(self, vertex: NED, u1: NED, u2: NED, poly_at: float, radius: float,
             tangent_m: float) -> None:
        if math.isinf(radius):
            return
        if radius == 0.0:
            self._append(poly_at, poly_at, 0.0, vertex, u1, _ZERO, 0.0)
            return
        cos_t = min(1.0, max(-1.0, _dot(u1, u2)))
        normal = _unit(_add(u2, u1, -cos_t))
        self._append(poly_at - tangent_m, poly_at + tangent_m, radius * math.acos(cos_t),
                     _add(vertex, u1, -tangent_m), u1, normal, radius)

    def _piece(self, starts: list[float], s: float) -> Piece:
        return self.pieces[min(max(bisect_right(starts, s) - 1, 0), len(self.pieces) - 1)]

    def to_curve(self, s_poly: float) -> float:
        """Curve arc length of the point reached at polyline arc length `s_poly`."""
        if not self.pieces or s_poly >= self.length_m:
            return self.curve_m
        p = self._piece(self._poly_starts, max(s_poly, 0.0))
        span = p.poly_end - p.poly_start
        f = (max(s_poly, 0.0) - p.poly_start) / span if span > 0.0 else 0.0
        return p.curve_start + (p.curve_end - p.curve_start) * min(max(f, 0.0), 1.0)

    def to_poly(self, s_curve: float) -> float:
        if not self.pieces or s_curve >= self.curve_m:
            return self.length_m
        p = self._piece(self._curve_starts, max(s_curve, 0.0))
        span = p.curve_end - p.curve_start
        f = (max(s_curve, 0.0) - p.curve_start) / span if span > 0.0 else 0.0
        return p.poly_start + (p.poly_end - p.poly_start) * min(max(f, 0.0), 1.0)

    def at(self, s_curve: float) -> tuple[NED, NED]:
        """Point and unit tangent at curve arc length `s_curve` (clamped to the path)."""
        if not self.pieces:
            return self.start, _ZERO
        if s_curve >= self.curve_m:
            return self.end, self.pieces[-1].tangent
        p = self._piece(self._curve_starts, max(s_curve, 0.0))
        local = min(max(s_curve - p.curve_start, 0.0), p.curve_end - p.curve_start)
        if not p.radius_m:
            return _add(p.origin, p.tangent, local), p.tangent
        phi = local / p.radius_m
        offset = _add(_add(_ZERO, p.normal, 1.0 - math.cos(phi)), p.tangent, math.sin(phi))
        tangent = _add(_add(_ZERO, p.tangent, math.cos(phi)), p.normal, math.sin(phi))
        return _add(p.origin, offset, p.radius_m), tangent
