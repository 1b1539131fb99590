"""The optimum a flight is judged against: under the ceiling, within the planner's altitude
band (not a fixed 2 m over the cruise), under obstacles as well as over, and with the
footprint chosen in one place."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest

from avoidd.config import default_config
from avoidd.geo import GeoPoint
from avoidd.sim.world import World
from avoidd.sim.world_file import BoxSpec, WorldSpec
from avoidd.sim.worldgen import generate
from avoidd.sim.yardstick import altitude_band, best_route, optimum_radius_m

HOME = GeoPoint(45.0, 7.0, 240.0)


def _wall(top_m: float, bottom_m: float = 0.0, ceiling_m: float | None = None) -> World:
    """A 30 m wide wall across the way at 8 m north: going round it is a long detour."""
    h = top_m - bottom_m
    return World(WorldSpec("t", HOME, ceiling_m=ceiling_m, obstacles=(
        BoxSpec((8.0, 0.0, -(bottom_m + h / 2)), (0.4, 30.0, h)),)))


def _config(**planning):
    c = default_config()
    return dataclasses.replace(c, planning=dataclasses.replace(c.planning, **planning))


LEGS = [(0.0, 0.0, -1.0), (16.0, 0.0, -1.0)]


def test_over_a_wall_higher_than_cruise_plus_2_m_when_the_band_allows() -> None:
    route = best_route(_wall(3.2), LEGS, _config())
    alt = -route.points[1][2]
    assert alt > 1.0 + 2.0  # the old cap: cruise + 2 m
    assert alt == pytest.approx(3.2 + 0.25 + 0.1)
    assert route.length_m == pytest.approx(math.hypot(16.0, 2 * (alt - 1.0)))


def test_the_ceiling_keeps_the_optimum_under_it() -> None:
    free = best_route(_wall(3.2), LEGS, _config())
    under = best_route(_wall(3.2, ceiling_m=3.5), LEGS, _config())
    assert under.length_m > free.length_m + 5.0  # round the wall's end instead
    assert all(-p[2] + 0.25 <= 3.5 for p in under.points)


def test_max_altitude_bounds_the_climb() -> None:
    route = best_route(_wall(3.2), LEGS, _config(max_altitude_m=3.0))
    assert all(-p[2] <= 3.0 for p in route.points)
    assert route.length_m > 30.0


def test_under_a_beam_when_that_is_shorter() -> None:
    route = best_route(_wall(2.5, bottom_m=1.4), [(0.0, 0.0, -1.6), (16.0, 0.0, -1.6)],
                       _config())
    alt = -route.points[1][2]
    assert alt == pytest.approx(1.4 - 0.25 - 0.1)
    assert route.length_m == pytest.approx(math.hypot(16.0, 2 * (1.6 - alt)))


def test_no_route_at_all_is_an_error() -> None:
    """The goal in a closed room of 3.2 m walls: over them only through the ceiling."""
    walls = tuple(BoxSpec((16.0 + n, e, -1.6), size, 0.0) for n, e, size in (
        (-2.0, 0.0, (0.2, 4.2, 3.2)), (2.0, 0.0, (0.2, 4.2, 3.2)),
        (0.0, -2.0, (4.2, 0.2, 3.2)), (0.0, 2.0, (4.2, 0.2, 3.2))))
    assert best_route(World(WorldSpec("t", HOME, obstacles=walls)), LEGS, _config())
    with pytest.raises(ValueError, match="no route"):
        best_route(World(WorldSpec("t", HOME, ceiling_m=3.4, obstacles=walls)), LEGS,
                   _config())


def test_the_band_is_the_state_box_moved_off_the_floor_limit() -> None:
    c = _config()
    assert altitude_band(1.0, c) == (0.8, 4.8)
    assert altitude_band(5.0, c) == (3.0, 7.0)
    assert altitude_band(29.0, c) == (26.0, 30.0)


def test_generated_corridors_are_judged_under_their_ceiling() -> None:
    for seed in range(4):
        g = generate("corridor", seed)
        route = best_route(World(g.spec), list(g.route), _config())
        assert all(-p[2] + 0.25 < g.spec.ceiling_m for p in route.points)


def test_the_footprint_is_the_planners() -> None:
    # The shipped config ("oriented") may pass where the box fits facing its way: half its
    # width; "disc": half its diagonal.
    assert optimum_radius_m(default_config()) == pytest.approx(0.4)
    oriented = SimpleNamespace(planning=SimpleNamespace(box_x_m=0.8, box_y_m=0.7,
                                                        footprint="oriented"))
    assert optimum_radius_m(oriented) == pytest.approx(0.35)
    disc = SimpleNamespace(planning=SimpleNamespace(box_x_m=0.8, box_y_m=0.6, footprint="disc"))
    assert optimum_radius_m(disc) == pytest.approx(0.5)
