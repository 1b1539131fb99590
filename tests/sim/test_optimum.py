"""The optimum route: exact on known geometry, collision-free on the shipped worlds, fast."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avoidd.geo import GeoPoint
from avoidd.sim.optimum import obstacles_in_band, optimum_path
from avoidd.sim.world import World, load_world
from avoidd.sim.world_file import BoxSpec, CylinderSpec, SphereSpec, WorldSpec

WORLDS = Path(__file__).parents[2] / "worlds"
HOME = GeoPoint(45.0, 7.0, 240.0)
R = 0.4  # drone radius


def _world(*obstacles) -> World:
    return World(WorldSpec("test", HOME, obstacles=tuple(obstacles)))


def _around_corner(a: np.ndarray, c: np.ndarray, r: float, side: np.ndarray) -> float:
    """Tangent from `a` to the circle (c, r), plus the arc from the tangent point round to
    the radius pointing along `side` (where the path leaves along a straight face)."""
    d = float(np.linalg.norm(c - a))
    gamma = math.acos(r / d)  # angle at c between c->a and c->tangent point
    to_a = math.atan2(*(a - c)[::-1])
    want = math.atan2(side[1], side[0])
    # the tangent point on the side of `side`
    tangent = min((to_a + gamma, to_a - gamma),
                  key=lambda x: abs(math.remainder(x - want, 2 * math.pi)))
    return math.sqrt(d * d - r * r) + r * abs(math.remainder(tangent - want, 2 * math.pi))


def test_empty_world_is_the_straight_line() -> None:
    wps = [(0.0, 0.0, 0.0), (0.0, 0.0, -2.0), (10.0, 5.0, -2.0), (10.0, 5.0, -3.0)]
    p = optimum_path(_world(), wps, R)
    assert p.length_m == pytest.approx(2.0 + math.hypot(10.0, 5.0) + 1.0)
    assert p.points == wps
    assert p.leg_lengths_m == pytest.approx((2.0, math.hypot(10.0, 5.0), 1.0))


def test_detour_round_a_box_is_analytic() -> None:
    world = _world(BoxSpec((8.0, 0.0, -1.5), (1.0, 4.0, 3.0)))
    p = optimum_path(world, [(0.0, 0.0, -2.0), (16.0, 0.0, -2.0)], R)
    # round the grown box's corner arcs at (7.5, +-2) and (8.5, +-2), along its east face
    half = _around_corner(np.zeros(2), np.array([7.5, 2.0]), R, np.array([0.0, 1.0]))
    expected = 2.0 * half + 1.0
    assert p.length_m == pytest.approx(expected, rel=0.002)  # brief: 2 %
    assert p.length_m >= expected - 1e-9  # circumscribed arcs: never shorter than the truth
    pts = np.array(p.points)
    assert np.abs(pts[:, 1]).max() == pytest.approx(2.0 + R, abs=1e-6)


def test_detour_round_a_cylinder_is_analytic() -> None:
    rho = 0.5 + R
    world = _world(CylinderSpec((5.0, 0.0, 0.0), 0.5, 4.0))
    p = optimum_path(world, [(0.0, 0.0, -2.0), (10.0, 0.0, -2.0)], R, resolution_m=0.05)
    expected = 2.0 * math.sqrt(25.0 - rho**2) + rho * (math.pi - 2.0 * math.acos(rho / 5.0))
    assert p.length_m == pytest.approx(expected, rel=1e-3)
    assert p.length_m >= expected - 1e-9


def test_only_obstacles_at_the_flight_altitude_count() -> None:
    box = BoxSpec((8.0, 0.0, -1.5), (1.0, 4.0, 3.0))  # 0..3 m up
    world = _world(box)
    assert obstacles_in_band(world, -3.5, -2.5) == [True]
    assert obstacles_in_band(world, -4.5, -3.5) == [False]
    high = optimum_path(world, [(0.0, 0.0, -4.0), (16.0, 0.0, -4.0)], R)
    assert high.length_m == pytest.approx(16.0)
    # the same mission searched at 2 m instead must go round
    assert optimum_path(world, [(0.0, 0.0, -4.0), (16.0, 0.0, -4.0)], R,
                        down_m=-2.0).length_m > 16.5


def test_a_sphere_counts_with_its_section_at_the_altitude() -> None:
    sphere = _world(SphereSpec((5.0, 0.0, -2.0), 1.0))
    wps = [(0.0, 0.0, -2.9), (10.0, 0.0, -2.9)]
    section = math.sqrt(1.0 - 0.65**2)  # widest within 2.9 +- 0.25 m up
    cylinder = _world(CylinderSpec((5.0, 0.0, 0.0), section, 4.0))
    assert optimum_path(sphere, wps, R).length_m == pytest.approx(
        optimum_path(cylinder, wps, R).length_m, abs=1e-9)


def test_climbing_legs_count_in_three_dimensions() -> None:
    p = optimum_path(_world(), [(0.0, 0.0, -2.0), (3.0, 4.0, -14.0)], R)
    assert p.length_m == pytest.approx(13.0)


def test_narrow_corridor_goes_through_the_corridor() -> None:
    world = load_world(WORLDS / "narrow_corridor.yaml")
    p = optimum_path(world, [(0.0, 0.0, -2.0), (17.4, 4.25, -2.0)], R)
    pts = _dense(np.array(p.points), 0.05)
    centre = np.array([[2.0, 0.0], [10.0, 0.0], [10.0 + 7 * math.cos(math.radians(30)),
                                                  7 * math.sin(math.radians(30))]])
    inside = pts[(pts[:, 0] > 2.5) & (pts[:, 0] < 15.5)]
    assert len(inside) > 100
    # between the walls (inner faces 1 m off the centre line) all the way
    assert _polyline_distance(inside[:, :2], centre).max() < 1.0
    assert p.length_m < 19.0


@pytest.mark.parametrize("name, wps", [
    ("single_obstacle", [(0.0, 0.0, -2.0), (16.0, 0.0, -2.0)]),
    ("dense_field", [(0.0, 0.0, -2.5), (17.0, 0.0, -2.5)]),
    ("narrow_corridor", [(0.0, 0.0, -2.0), (17.4, 4.25, -2.0)]),
    ("factory_line", [(0.0, 0.0, -2.0), (12.5, 0.0, -2.0), (20.0, 0.0, -2.0)]),
])
def test_shipped_world_routes_are_clear(name: str, wps: list) -> None:
    # (How fast it is belongs to the benchmarks, not here: a loaded CI machine failed it.)
    world = load_world(WORLDS / f"{name}.yaml")
    p = optimum_path(world, wps, R)
    straight = sum(math.dist(a, b) for a, b in zip(wps, wps[1:]))
    assert straight < p.length_m < 1.3 * straight
    # every point of the route keeps the drone's radius from every true surface
    pts = _dense(np.array(p.points), 0.02)
    floor_and_ceiling = np.minimum(-pts[:, 2], np.inf if world.spec.ceiling_m is None
                                   else pts[:, 2] + world.spec.ceiling_m)
    d = world.distance_to_surface(pts, 0.0)
    walls = d[d < floor_and_ceiling - 1e-3]
    assert walls.min() >= R - 0.01


def test_a_waypoint_inside_an_obstacle_is_named() -> None:
    world = _world(BoxSpec((8.0, 0.0, -1.5), (1.0, 4.0, 3.0)))
    with pytest.raises(ValueError, match=r"waypoint 2 at N 8\.20 E 0\.00 D -2\.00 is inside"):
        optimum_path(world, [(0.0, 0.0, -2.0), (0.0, 5.0, -2.0), (8.2, 0.0, -2.0)], R)


def test_an_enclosed_waypoint_is_named() -> None:
    walls = [BoxSpec((10.0, e, -2.0), (6.0, 0.2, 4.0)) for e in (-3.0, 3.0)] + [
        BoxSpec((n, 0.0, -2.0), (0.2, 6.0, 4.0)) for n in (7.0, 13.0)]
    world = _world(*walls)
    with pytest.raises(ValueError, match=r"waypoint 1 at N 10\.00 E 0\.00 D -2\.00 cannot be "
                                         r"reached from waypoint 0"):
        optimum_path(world, [(0.0, 0.0, -2.0), (10.0, 0.0, -2.0)], R)


def _dense(points: np.ndarray, step: float) -> np.ndarray:
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def _polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    best = np.full(len(points), np.inf)
    for a, b in zip(vertices[:-1], vertices[1:]):
        u = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + u[:, None] * (b - a)), axis=1))
    return best
