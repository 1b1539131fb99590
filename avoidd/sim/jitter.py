"""Seeded variations of a world and a mission, so a scenario suite flies more than one layout.

Static obstacles move horizontally by offsets drawn uniformly over a disc; moving obstacles
and every vertical position stay as they are. What the world file says decides the rest:

- Obstacles with the same `group` are one rigid structure (a wall with its window, a
  corridor's walls and joints, narrow_corridor's walls and fence) and move by one offset, so
  the structure keeps its exact shape; only where it stands relative to home changes.
  Obstacles with no group move each on its own.
- The disc's radius is `obstacle_m`, or the world's `jitter_max_m` where that is smaller
  (factory_line's 0.1 m: its passages of about 2 m keep at least 1.8 m, and joints between
  hall walls open by at most 0.2 m, too narrow to fly through).
- Two obstacles moving on their own narrow a gap by at most twice the radius (dense_field's
  1.5 m gaps keep 0.9 m at the default 0.3 m).

Offsets are drawn in file order, one per ungrouped obstacle and one at each group's first
obstacle, so a world whose obstacles are all ungrouped, or all in one group, draws exactly
the offsets it drew before groups existed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from avoidd.geometry import NED
from avoidd.sim.world_file import BoxSpec, CylinderSpec, ObstacleSpec, SphereSpec, WorldSpec

_SAME_PLACE_M = 1e-6  # waypoints closer than this horizontally are one place (e.g. stacked)


def jitter_world(spec: WorldSpec, rng: np.random.Generator, obstacle_m: float = 0.3
                 ) -> WorldSpec:
    """A copy of `spec` with its static obstacles moved as the module docstring says."""
    limit = min(obstacle_m, math.inf if spec.jitter_max_m is None else spec.jitter_max_m)
    groups: dict[str, tuple[float, float]] = {}
    obstacles = []
    for o in spec.obstacles:
        if not o.group:
            shift = _disc(rng, limit)
        elif o.group in groups:
            shift = groups[o.group]
        else:
            shift = groups[o.group] = _disc(rng, limit)
        obstacles.append(_moved(o, shift))
    return replace(spec, obstacles=tuple(obstacles))


def jitter_mission(waypoints: Sequence[Sequence[float]], rng: np.random.Generator,
                   start_m: float = 0.5, goal_m: float = 0.5) -> list[NED]:
    """The waypoints with the start moved horizontally by up to `start_m` and the goal by up
    to `goal_m` (uniform over a disc); downs and the waypoints between stay.

    The start is the first waypoint together with those straight above or below it (home,
    take-off top); the goal likewise is the last one with those stacked on it (the landing).
    """
    points = [(float(p[0]), float(p[1]), float(p[2])) for p in waypoints]
    if not points:
        return []
    first, last = _stack(points), len(points) - _stack(points[::-1])
    start, goal = _disc(rng, start_m), _disc(rng, goal_m)
    out = []
    for i, (n, e, d) in enumerate(points):
        shift = start if i < first else goal if i >= last else (0.0, 0.0)
        out.append((n + shift[0], e + shift[1], d))
    return out


def _stack(points: list[NED]) -> int:
    """How many leading points share the first one's horizontal position."""
    count = 1
    while count < len(points) and math.dist(points[count][:2], points[0][:2]) < _SAME_PLACE_M:
        count += 1
    return count


def _disc(rng: np.random.Generator, radius: float) -> tuple[float, float]:
    """A point drawn uniformly over a disc of `radius` about the origin."""
    r = radius * math.sqrt(rng.random())
    a = 2.0 * math.pi * rng.random()
    return r * math.cos(a), r * math.sin(a)


def _moved(spec: ObstacleSpec, shift: tuple[float, float]) -> ObstacleSpec:
    dn, de = shift
    if isinstance(spec, (BoxSpec, SphereSpec)):
        n, e, d = spec.center_ned
        return replace(spec, center_ned=(n + dn, e + de, d))
    if isinstance(spec, CylinderSpec):
        n, e, d = spec.base_ned
        return replace(spec, base_ned=(n + dn, e + de, d))
    n, e, d = spec.position_ned
    return replace(spec, position_ned=(n + dn, e + de, d))
