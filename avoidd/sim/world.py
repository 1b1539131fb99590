"""The simulated world: static and moving obstacles as triangle meshes, queried at a sim time.

One geometry serves everything that needs the truth: the depth camera ray-casts it, the
map's spurious points are measured against it, and flown tracks are checked for collisions
with it. Times `t_s` are simulator seconds since boot (the clock of MAVLink's time_boot_ms);
positions are local NED metres.

Cylinders and spheres are tessellated for ray casting and distances (32 segments round: the
facets lie within about 1 % of the radius inside the true surface); that mesh *is* the truth
the camera sees. `box_clearance` instead uses exact convex primitives (python-fcl).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np
import open3d as o3d

from avoidd.geo import GeoPoint
from avoidd.geometry import rotation_from_euler
from avoidd.sim.world_file import (
    BoxSpec,
    CylinderSpec,
    MeshSpec,
    MovingSpec,
    ObstacleSpec,
    SphereSpec,
    WorldError,
    WorldSpec,
    parse_world_file,
)

FLOOR_HALF_SIZE_M = 500.0  # the ground and ceiling are squares this far around the origin
ROUND_SEGMENTS = 32
_Z_UP_TO_NED = np.diag([1.0, -1.0, -1.0])  # mesh files: x north, y west, z up


@dataclass
class _Solid:
    """One obstacle in its own frame (world for static ones, centred for moving ones)."""

    vertices: np.ndarray  # (n, 3) float64
    triangles: np.ndarray  # (m, 3) uint32
    outline_ne: np.ndarray  # (k, 2) top-down polygon, north/east
    collision: fcl.CollisionObject
    rotation: np.ndarray  # of the collision geometry in the solid's frame
    translation: np.ndarray
    exact: bool  # a convex primitive: fcl gives penetration depth when it intersects
    volume: o3d.t.geometry.RaycastingScene | None = None  # a mesh's, for "is it inside?"


class _Walk:
    """Constant-speed travel around a closed polyline (the last point joins the first)."""

    def __init__(self, spec: MovingSpec) -> None:
        self.points = np.asarray(spec.path_ned, dtype=float)
        ends = np.roll(self.points, -1, axis=0)
        self.lengths = np.linalg.norm(ends - self.points, axis=1)
        self.starts = np.concatenate([[0.0], np.cumsum(self.lengths)[:-1]])
        self.perimeter = float(self.lengths.sum())
        self.speed = spec.speed_m_s

    def position(self, t_s: float) -> np.ndarray:
        s = (self.speed * t_s) % self.perimeter
        i = int(np.searchsorted(self.starts, s, side="right") - 1)
        i = min(max(i, 0), len(self.points) - 1)
        while self.lengths[i] == 0.0:
            i = (i + 1) % len(self.points)
        u = min((s - self.starts[i]) / self.lengths[i], 1.0)
        return self.points[i] + u * (self.points[(i + 1) % len(self.points)] - self.points[i])


class World:
    """Obstacles at any sim time, for rendering, distances, clearances and plots."""

    def __init__(self, spec: WorldSpec) -> None:
        self.spec = spec
        self.name = spec.name
        self.home: GeoPoint = spec.home
        self._static = [_solid(o) for o in spec.obstacles]
        self._moving = [_solid(m.shape) for m in spec.moving]
        self._walks = [_Walk(m) for m in spec.moving]
        planes = []
        if spec.floor:
            planes.append(_plane(0.0))
        if spec.ceiling_m is not None:
            planes.append(_plane(-spec.ceiling_m))
        static = _merge([(s.vertices, s.triangles) for s in self._static] + planes)
        self._has_static = static is not None
        self._static_tensors = (
            (_tensor(static[0], np.float32), _tensor(static[1], np.uint32)) if static else None)
        moving = _merge([(s.vertices, s.triangles) for s in self._moving])
        self._moving_triangles = _tensor(moving[1], np.uint32) if moving else None
        self._static_scene: o3d.t.geometry.RaycastingScene | None = None
        self._last_scene: tuple[float, o3d.t.geometry.RaycastingScene] | None = None

    # --- moving obstacles ------------------------------------------------------------------
    def moving_positions(self, t_s: float) -> dict[str, np.ndarray]:
        """Centre (NED) of every moving obstacle at `t_s`, by name."""
        return {m.name: w.position(t_s) for m, w in zip(self.spec.moving, self._walks)}

    def _offsets(self, t_s: float) -> list[np.ndarray]:
        return [w.position(t_s) for w in self._walks]

    # --- ray casting -----------------------------------------------------------------------
    def scene_at(self, t_s: float) -> o3d.t.geometry.RaycastingScene:
        """A committed (ready to query) scene with the moving obstacles where they are at t_s.

        Static-only worlds share one scene; otherwise the last scene is reused for the same
        t_s, so a render and a distance query at one instant build it once.
        """
        if not self._moving:
            if self._static_scene is None:
                self._static_scene = self._build_scene(None)
            return self._static_scene
        last = self._last_scene
        if last is not None and last[0] == t_s:
            return last[1]
        moved = np.concatenate([s.vertices + off for s, off in
                                zip(self._moving, self._offsets(t_s))])
        scene = self._build_scene(moved)
        self._last_scene = (t_s, scene)
        return scene

    def _build_scene(self, moving_vertices: np.ndarray | None) -> o3d.t.geometry.RaycastingScene:
        scene = o3d.t.geometry.RaycastingScene()
        if self._static_tensors is not None:
            scene.add_triangles(*self._static_tensors)
        if moving_vertices is not None and self._moving_triangles is not None:
            scene.add_triangles(_tensor(moving_vertices, np.float32), self._moving_triangles)
        # The BVH is built lazily by the first query; do it here, on the caller's thread, so
        # a scene handed to another thread is only ever read.
        scene.cast_rays(o3d.core.Tensor(np.array([[0, 0, 0, 0, 0, 1]], dtype=np.float32)))
        return scene

    # --- distances -------------------------------------------------------------------------
    def distance_to_surface(self, points_ned: np.ndarray, t_s: float) -> np.ndarray:
        """Unsigned distance (m) from each (N, 3) NED point to the nearest true surface at t_s,
        floor and ceiling included; inf when the world has no surfaces at all."""
        points = np.asarray(points_ned, dtype=np.float32).reshape(-1, 3)
        if not self._has_static and not self._moving:
            return np.full(len(points), np.inf)
        distance = self.scene_at(t_s).compute_distance(o3d.core.Tensor(points))
        return distance.numpy().astype(float)

    def box_clearance(self, center_ned: np.ndarray, half_extents_m: np.ndarray,
                      yaw_rad: float, t_s: float, include_floor: bool = False) -> float:
        """Smallest distance (m) from a box (the drone: level, turned by yaw, half extents in
        body FRD) to any obstacle or the ceiling at t_s; <= 0 when they intersect.

        Exact (python-fcl) for boxes, cylinders and spheres, where an intersection gives minus
        the penetration depth; a mesh obstacle that intersects the box, or holds its centre
        (closed meshes only), gives 0. The floor is left out by default so that standing on
        the ground is not a collision.
        """
        center = np.asarray(center_ned, dtype=float)
        half = np.asarray(half_extents_m, dtype=float)
        drone = fcl.CollisionObject(fcl.Box(*(2.0 * half)),
                                    fcl.Transform(rotation_from_euler(0.0, 0.0, yaw_rad),
                                                  center))
        best = math.inf
        if include_floor and self.spec.floor:
            best = -(center[2] + half[2])
        if self.spec.ceiling_m is not None:
            best = min(best, center[2] - half[2] + self.spec.ceiling_m)
        for solid, offset in zip(self._moving, self._offsets(t_s)):
            solid.collision.setTransform(fcl.Transform(solid.rotation,
                                                       solid.translation + offset))
        request = fcl.DistanceRequest(enable_signed_distance=True)
        for solid in self._static + self._moving:
            d = fcl.distance(drone, solid.collision, request, fcl.DistanceResult())
            if not solid.exact and (d < 0.0 or _inside(solid, center)):
                d = 0.0  # fcl sees a mesh as a surface: no depth, and blind to "inside"
            best = min(best, d)
        return float(best)

    def mover_clearance(self, center_ned: np.ndarray, half_extents_m: np.ndarray,
                        yaw_rad: float, t_s: float, name: str) -> float:
        """As `box_clearance`, against the moving obstacle `name` alone."""
        drone = fcl.CollisionObject(fcl.Box(*(2.0 * np.asarray(half_extents_m, float))),
                                    fcl.Transform(rotation_from_euler(0.0, 0.0, yaw_rad),
                                                  np.asarray(center_ned, float)))
        k = [m.name for m in self.spec.moving].index(name)
        solid, offset = self._moving[k], self._offsets(t_s)[k]
        solid.collision.setTransform(fcl.Transform(solid.rotation, solid.translation + offset))
        request = fcl.DistanceRequest(enable_signed_distance=True)
        return float(fcl.distance(drone, solid.collision, request, fcl.DistanceResult()))

    # --- plots -----------------------------------------------------------------------------
    def outlines_at(self, t_s: float) -> list[np.ndarray]:
        """Top-down (north, east) polygon of every obstacle at t_s: static first, then moving
        in file order. Meshes give their convex hull."""
        out = [s.outline_ne.copy() for s in self._static]
        for solid, offset in zip(self._moving, self._offsets(t_s)):
            out.append(solid.outline_ne + offset[:2])
        return out


def load_world(path: str | Path) -> World:
    """Parse, check and build the world in `path`; WorldError names any problem's line."""
    return World(parse_world_file(path))


# --- geometry builders ---------------------------------------------------------------------
def _solid(spec: ObstacleSpec) -> _Solid:
    if isinstance(spec, BoxSpec):
        return _box(spec)
    if isinstance(spec, CylinderSpec):
        return _cylinder(spec)
    if isinstance(spec, SphereSpec):
        return _sphere(spec)
    return _mesh(spec)


def _yaw(deg: float) -> np.ndarray:
    return rotation_from_euler(0.0, 0.0, math.radians(deg))


def _arrays(mesh: o3d.geometry.TriangleMesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.triangles, dtype=np.uint32)


def _box(spec: BoxSpec) -> _Solid:
    size = np.asarray(spec.size_m)
    rot, center = _yaw(spec.yaw_deg), np.asarray(spec.center_ned, dtype=float)
    v, t = _arrays(o3d.geometry.TriangleMesh.create_box(*size))
    v = (v - size / 2.0) @ rot.T + center
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * size[:2] / 2.0
    outline = corners @ rot[:2, :2].T + center[:2]
    return _Solid(v, t, outline, fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rot, center)),
                  rot, center, exact=True)


def _circle(center_ne: np.ndarray, radius: float) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, ROUND_SEGMENTS, endpoint=False)
    return center_ne + radius * np.column_stack([np.cos(a), np.sin(a)])


def _cylinder(spec: CylinderSpec) -> _Solid:
    center = np.asarray(spec.base_ned, dtype=float) - [0.0, 0.0, spec.height_m / 2.0]
    mesh = o3d.geometry.TriangleMesh.create_cylinder(spec.radius_m, spec.height_m,
                                                     ROUND_SEGMENTS)
    v, t = _arrays(mesh)
    geometry = fcl.Cylinder(spec.radius_m, spec.height_m)
    return _Solid(v + center, t, _circle(center[:2], spec.radius_m),
                  fcl.CollisionObject(geometry, fcl.Transform(center)), np.eye(3), center,
                  exact=True)


def _sphere(spec: SphereSpec) -> _Solid:
    center = np.asarray(spec.center_ned, dtype=float)
    v, t = _arrays(o3d.geometry.TriangleMesh.create_sphere(spec.radius_m, ROUND_SEGMENTS // 2))
    return _Solid(v + center, t, _circle(center[:2], spec.radius_m),
                  fcl.CollisionObject(fcl.Sphere(spec.radius_m), fcl.Transform(center)),
                  np.eye(3), center, exact=True)


def _mesh(spec: MeshSpec) -> _Solid:
    mesh = o3d.io.read_triangle_mesh(str(spec.path))
    v, t = _arrays(mesh)
    if len(t) == 0:
        raise WorldError(f"{spec.where}: no triangles in {spec.path}")
    rot = _yaw(spec.yaw_deg)
    v = (spec.scale * v) @ (rot @ _Z_UP_TO_NED).T + np.asarray(spec.position_ned, dtype=float)
    model = fcl.BVHModel()
    model.beginModel(len(v), len(t))
    model.addSubModel(v, t.astype(np.int64))
    model.endModel()
    volume = o3d.t.geometry.RaycastingScene()
    volume.add_triangles(_tensor(v, np.float32), _tensor(t, np.uint32))
    return _Solid(v, t, _convex_hull(v[:, :2]), fcl.CollisionObject(model, fcl.Transform()),
                  np.eye(3), np.zeros(3), exact=False, volume=volume)


def _inside(solid: _Solid, point_ned: np.ndarray) -> bool:
    if solid.volume is None:
        return False
    query = o3d.core.Tensor(np.asarray(point_ned, dtype=np.float32).reshape(1, 3))
    return bool(solid.volume.compute_occupancy(query).numpy()[0] > 0.5)


def _plane(down_m: float) -> tuple[np.ndarray, np.ndarray]:
    h = FLOOR_HALF_SIZE_M
    v = np.array([[-h, -h, down_m], [h, -h, down_m], [h, h, down_m], [-h, h, down_m]])
    return v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)


def _merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray] | None:
    if not parts:
        return None
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    vertices = np.concatenate([v for v, _ in parts])
    triangles = np.concatenate([t + off for (_, t), off in zip(parts, offsets)])
    return vertices, triangles.astype(np.uint32)


def _tensor(array: np.ndarray, dtype: type) -> o3d.core.Tensor:
    return o3d.core.Tensor(np.ascontiguousarray(array, dtype=dtype))


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain: the hull of (N, 2) points, counter-clockwise."""
    pts = np.unique(np.round(points, 6), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq: np.ndarray) -> list[np.ndarray]:
        chain: list[np.ndarray] = []
        for p in seq:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0.0:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))
