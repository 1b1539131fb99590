"""The shortest collision-free route through the true world: the yardstick for flown paths.

A flown path is judged by how much longer it is than the best one possible. Shipped worlds
are vertical extrusions standing on the floor, so at a leg's altitude the problem is 2D:
every static obstacle whose vertical extent overlaps the leg's altitude band (the legs'
downs, widened by the drone's half height `HALF_HEIGHT_M`) is its top-down outline, grown
by the drone's horizontal radius (a disc: the drone yaws along its path). Moving obstacles
are ignored: the optimum is that of the static world, so waiting or dodging costs show up as
extra length or time.

The grown outlines are convex polygons, so the shortest path bends only at their corners: a
reduced visibility graph (edges tangent at both ends) searched with A* gives it exactly, up
to the polygons that stand for round parts (disc corners, cylinders, spheres). Those are
circumscribed with sides of `resolution_m`, so they are never smaller than the truth and a
path around one is at most about (resolution / radius)^2 / 12 longer than the true arc
(0.5 % of the wrapped arc at radius 0.4 m, 0.1 m sides). Meshes count at every altitude (their
vertical extent is not known here) and use their convex hull, as `World.outlines_at` does.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from avoidd.geometry import NED
from avoidd.sim.world import World
from avoidd.sim.world_file import BoxSpec, CylinderSpec, MeshSpec, ObstacleSpec, SphereSpec

HALF_HEIGHT_M = 0.25  # the drone's half height: obstacles this close in altitude count
_EPS_M = 1e-6  # a point this far inside an outline is in it; on the edge is free


@dataclass(frozen=True)
class OptimumPath:
    """The route as NED points (waypoints included) and its 3D length; climbs count, with the
    down changing linearly along each leg's horizontal path."""

    points: list[NED]
    length_m: float
    leg_lengths_m: tuple[float, ...]


def optimum_path(world: World, waypoints_ned: Sequence[Sequence[float]], half_extent_m: float,
                 down_m: float | None = None, resolution_m: float = 0.1) -> OptimumPath:
    """Shortest route visiting `waypoints_ned` in order for a drone of horizontal radius
    `half_extent_m`; with `down_m`, every leg is searched at that altitude instead of its own.

    The radius is the caller's choice: a box's half width for a drone facing its way, or
    the hypotenuse of its half extents for any yaw. `resolution_m` is the longest side of
    the polygons standing for round parts. Raises ValueError naming the waypoint that is
    inside an obstacle or cannot be reached.
    """
    wps = np.asarray(waypoints_ned, dtype=float).reshape(-1, 3)
    if len(wps) == 0:
        raise ValueError("optimum_path needs at least one waypoint")
    if half_extent_m < 0.0 or resolution_m <= 0.0:
        raise ValueError(f"need half_extent_m >= 0 and resolution_m > 0, got {half_extent_m}, "
                         f"{resolution_m}")
    spaces: dict[tuple[float, float], _FreeSpace] = {}
    points: list[NED] = [_ned(wps[0])]
    legs: list[float] = []
    for i in range(1, len(wps)):
        a, b = wps[i - 1], wps[i]
        downs = (down_m, down_m) if down_m is not None else (a[2], b[2])
        band = (min(downs) - HALF_HEIGHT_M, max(downs) + HALF_HEIGHT_M)
        if band not in spaces:
            spaces[band] = _FreeSpace(_grown_outlines(world, band, half_extent_m, resolution_m))
        leg = _leg_points(spaces[band], a, b, i)
        legs.append(float(np.linalg.norm(np.diff(leg, axis=0), axis=1).sum()))
        points.extend(_ned(p) for p in leg[1:])
    return OptimumPath(points, float(sum(legs)), tuple(legs))


def obstacles_in_band(world: World, top_down_m: float, bottom_down_m: float) -> list[bool]:
    """For each static obstacle (file order), whether it reaches into the band of downs
    between `top_down_m` and `bottom_down_m` (top is the smaller, as up is negative)."""
    return [vertical_extent(o)[0] < bottom_down_m and vertical_extent(o)[1] > top_down_m
            for o in world.spec.obstacles]


# --- obstacles at an altitude --------------------------------------------------------------
def vertical_extent(spec: ObstacleSpec) -> tuple[float, float]:
    """Top and bottom down (m) of an obstacle; a mesh reaches everywhere (unknown here)."""
    if isinstance(spec, BoxSpec):
        return spec.center_ned[2] - spec.size_m[2] / 2.0, spec.center_ned[2] + spec.size_m[2] / 2.0
    if isinstance(spec, CylinderSpec):
        return spec.base_ned[2] - spec.height_m, spec.base_ned[2]
    if isinstance(spec, SphereSpec):
        return spec.center_ned[2] - spec.radius_m, spec.center_ned[2] + spec.radius_m
    return -math.inf, math.inf


def _grown_outlines(world: World, band: tuple[float, float], radius: float,
                    side: float) -> list[np.ndarray]:
    outlines = world.outlines_at(0.0)
    inside = obstacles_in_band(world, *band)
    grown = []
    for spec, outline, counts in zip(world.spec.obstacles, outlines, inside):
        if not counts:
            continue
        if isinstance(spec, CylinderSpec):
            grown.append(_circle(np.asarray(spec.base_ned[:2]), spec.radius_m + radius, side))
        elif isinstance(spec, SphereSpec):
            grown.append(_circle(np.asarray(spec.center_ned[:2]),
                                 _sphere_radius(spec, band) + radius, side))
        elif isinstance(spec, (BoxSpec, MeshSpec)):
            grown.append(_inflate(outline, radius, side))
    return grown


def _sphere_radius(spec: SphereSpec, band: tuple[float, float]) -> float:
    """Widest horizontal section of a sphere within a band of downs."""
    c = spec.center_ned[2]
    dz = max(band[0] - c, c - band[1], 0.0)
    return math.sqrt(max(spec.radius_m ** 2 - dz ** 2, 0.0))


def _circle(center: np.ndarray, radius: float, side: float) -> np.ndarray:
    """A regular polygon circumscribing the circle, sides at most about `side` long."""
    n = max(8, math.ceil(2.0 * math.pi * radius / side))
    a = 2.0 * math.pi * (np.arange(n) + 0.5) / n
    return center + radius / math.cos(math.pi / n) * np.column_stack([np.cos(a), np.sin(a)])


def _inflate(outline: np.ndarray, radius: float, side: float) -> np.ndarray:
    """Minkowski sum of a convex polygon and a disc: edges pushed out exactly, corners as
    circumscribed arcs. Returned counter-clockwise (north as x, east as y)."""
    poly = np.asarray(outline, dtype=float)
    if _area2(poly) < 0.0:
        poly = poly[::-1]
    if radius <= 0.0 or len(poly) < 2:
        return poly if radius <= 0.0 else _circle(poly[0], radius, side)
    edges = np.roll(poly, -1, axis=0) - poly
    normal_angle = np.arctan2(-edges[:, 0], edges[:, 1])  # outward normal (e_y, -e_x)
    out: list[np.ndarray] = []
    for i, p in enumerate(poly):
        a0, a1 = normal_angle[i - 1], normal_angle[i]
        sweep = (a1 - a0) % (2.0 * math.pi)
        m = max(1, math.ceil(sweep / (math.pi / 4.0)), math.ceil(sweep * radius / side))
        step = sweep / m
        mids = a0 + (np.arange(m) + 0.5) * step
        out.append(p + radius * _unit(np.array([a0])))
        out.append(p + radius / math.cos(step / 2.0) * _unit(mids))
        out.append(p + radius * _unit(np.array([a1])))
    ring = np.concatenate(out)
    keep = np.linalg.norm(ring - np.roll(ring, 1, axis=0), axis=1) > 1e-9
    return ring[keep]


def _unit(angles: np.ndarray) -> np.ndarray:
    return np.column_stack([np.cos(angles), np.sin(angles)])


def _area2(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


# --- the visibility graph ------------------------------------------------------------------
class _FreeSpace:
    """Convex grown outlines and the tangent visibility graph between their corners."""

    def __init__(self, polygons: list[np.ndarray]) -> None:
        self.polygons = polygons
        self._planes = [_half_planes(p) for p in polygons]
        self._boxes = np.array([[*p.min(axis=0), *p.max(axis=0)] for p in polygons]
                               ).reshape(-1, 4)
        if polygons:
            owner = np.concatenate([np.full(len(p), k) for k, p in enumerate(polygons)])
            vertices = np.concatenate(polygons)
            prev = np.concatenate([np.roll(p, 1, axis=0) for p in polygons])
            nxt = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
        else:
            owner, vertices = np.zeros(0, dtype=int), np.zeros((0, 2))
            prev = nxt = vertices
        free = np.ones(len(vertices), dtype=bool)
        for k, (normals, offsets) in enumerate(self._planes):
            held = np.all(vertices @ normals.T - offsets < -_EPS_M, axis=1)
            free &= ~held | (owner == k)
        self.vertices, self._prev, self._next = vertices[free], prev[free], nxt[free]

    def inside(self, point: np.ndarray) -> int | None:
        """Index of a polygon that holds `point` strictly inside, or None."""
        for k, (normals, offsets) in enumerate(self._planes):
            if np.all(normals @ point - offsets < -_EPS_M):
                return k
        return None

    def tangent(self, observers: np.ndarray) -> np.ndarray:
        """(observers, vertices): the line from the observer touches the vertex's polygon
        there without entering it (a shortest path can only bend at such corners)."""
        q = observers[:, None, :]
        d = self.vertices[None, :, :] - q
        cp = _sin(d, self._prev[None, :, :] - q)
        cn = _sin(d, self._next[None, :, :] - q)
        tol = 1e-9
        return ~(((cp > tol) & (cn < -tol)) | ((cp < -tol) & (cn > tol)))

    def clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """For segments a[i]-b[i], whether none enters a polygon's interior."""
        ok = np.ones(len(a), dtype=bool)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        for (normals, offsets), box in zip(self._planes, self._boxes):
            near = np.flatnonzero(ok & (lo[:, 0] < box[2]) & (hi[:, 0] > box[0])
                                  & (lo[:, 1] < box[3]) & (hi[:, 1] > box[1]))
            if len(near):
                ok[near] = ~_enters(a[near], b[near], normals, offsets)
        return ok

    @cached_property
    def adjacency(self) -> list[list[tuple[int, float]]]:
        """Corner-to-corner edges, built on first need (a leg in the clear never needs it)."""
        n = len(self.vertices)
        adjacency: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        if n == 0:
            return adjacency
        t = self.tangent(self.vertices)
        i, j = np.nonzero(np.triu(t & t.T, k=1))
        keep = self.clear(self.vertices[i], self.vertices[j])
        i, j = i[keep], j[keep]
        lengths = np.linalg.norm(self.vertices[i] - self.vertices[j], axis=1)
        for u, v, length in zip(i.tolist(), j.tolist(), lengths.tolist()):
            adjacency[u].append((v, length))
            adjacency[v].append((u, length))
        return adjacency

    def visible(self, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Corners reachable in a straight line from `point` that a path could bend at."""
        candidates = np.flatnonzero(self.tangent(point[None, :])[0])
        ends = self.vertices[candidates]
        ok = self.clear(np.repeat(point[None, :], len(ends), axis=0), ends)
        chosen = candidates[ok]
        return chosen, np.linalg.norm(self.vertices[chosen] - point, axis=1)

    def shortest(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A* from start to goal over the graph; the (k, 2) path or None when cut off."""
        if bool(self.clear(start[None, :], goal[None, :])[0]):
            return np.array([start, goal])
        n = len(self.vertices)
        start_id, goal_id = n, n + 1
        to_goal = dict(zip(*(x.tolist() for x in self.visible(goal))))
        first = self.visible(start)

        def h(k: int) -> float:
            return float(np.linalg.norm(self.vertices[k] - goal)) if k < n else 0.0

        cost = {start_id: 0.0}
        parent: dict[int, int] = {}
        heap = [(h(start_id), 0.0, start_id)]
        done: set[int] = set()
        while heap:
            _, g, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            if u == goal_id:
                return self._trace(parent, goal_id, start, goal)
            if u == start_id:
                edges = zip(first[0].tolist(), first[1].tolist())
            else:
                edges = list(self.adjacency[u])
                if u in to_goal:
                    edges.append((goal_id, to_goal[u]))
            for v, length in edges:
                g2 = g + length
                if g2 < cost.get(v, math.inf):
                    cost[v], parent[v] = g2, u
                    heapq.heappush(heap, (g2 + h(v), g2, v))
        return None

    def _trace(self, parent: dict[int, int], goal_id: int, start: np.ndarray,
               goal: np.ndarray) -> np.ndarray:
        chain = [goal_id]
        while chain[-1] in parent:
            chain.append(parent[chain[-1]])
        n = len(self.vertices)
        return np.array([start if k == n else goal if k == goal_id else self.vertices[k]
                         for k in reversed(chain)])


def _half_planes(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals and offsets of a counter-clockwise convex polygon's edges."""
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.einsum("ij,ij->i", normals, poly)


def _enters(a: np.ndarray, b: np.ndarray, normals: np.ndarray, offsets: np.ndarray
            ) -> np.ndarray:
    """Cyrus-Beck: whether each segment has a stretch strictly inside the convex polygon."""
    f0 = a @ normals.T - offsets + _EPS_M
    f1 = b @ normals.T - offsets + _EPS_M
    df = f1 - f0
    with np.errstate(divide="ignore", invalid="ignore"):
        cross_t = -f0 / df
    t_in = np.where(df < 0.0, cross_t, -np.inf).max(axis=1, initial=0.0)
    t_out = np.where(df > 0.0, cross_t, np.inf).min(axis=1, initial=1.0)
    parallel_out = ((df == 0.0) & (f0 >= 0.0)).any(axis=1)
    length = np.linalg.norm(b - a, axis=1)
    return ~parallel_out & ((t_out - t_in) * length > 1e-9)


def _sin(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sine of the angle from u to v (0 where either is zero)."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    norms = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    return np.divide(cross, norms, out=np.zeros_like(cross), where=norms > 1e-12)


def _leg_points(space: _FreeSpace, a: np.ndarray, b: np.ndarray, index: int) -> np.ndarray:
    """One leg's 3D points, the down changing linearly along the horizontal path."""
    for k, p in ((index - 1, a), (index, b)):
        hit = space.inside(p[:2])
        if hit is not None:
            raise ValueError(f"waypoint {k} at {_where(p)} is inside an obstacle (grown "
                             f"outline {hit} at that altitude): no path reaches it")
    flat = space.shortest(a[:2], b[:2])
    if flat is None:
        raise ValueError(f"waypoint {index} at {_where(b)} cannot be reached from waypoint "
                         f"{index - 1} at {_where(a)}: obstacles close it off at that altitude")
    run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(flat, axis=0), axis=1))])
    frac = run / run[-1] if run[-1] > 0.0 else np.linspace(0.0, 1.0, len(run))
    return np.column_stack([flat, a[2] + frac * (b[2] - a[2])])


def _where(p: np.ndarray) -> str:
    return f"N {p[0]:.2f} E {p[1]:.2f} D {p[2]:.2f}"


def _ned(p: np.ndarray) -> NED:
    return float(p[0]), float(p[1]), float(p[2])
