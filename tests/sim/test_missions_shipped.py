"""Each shipped world has a mission in missions/ that is well formed, starts and ends clear of
obstacles, must avoid something, and can be flown (also when world and mission are jittered).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avoidd.mavlink.codec import mavlink
from avoidd.mission.wpl import read_wpl
from avoidd.sim.jitter import jitter_mission, jitter_world
from avoidd.sim.optimum import optimum_path
from avoidd.sim.route import mission_route
from avoidd.sim.world import World, load_world

ROOT = Path(__file__).parents[2]
NAMES = sorted(p.stem for p in (ROOT / "worlds").glob("*.yaml"))
# the planner's box footprint over every yaw: 0.8 x 0.8 m turned any way
DRONE_RADIUS_M = math.hypot(0.4, 0.4)
CLEARANCE_M = 0.8
TIMES_S = np.arange(0.0, 60.0, 0.5)  # moving obstacles: anywhere they walk in a minute


def _route(name: str, world: World) -> list[tuple[float, float, float]]:
    return mission_route(read_wpl(ROOT / "missions" / f"{name}.waypoints"), world.home)


def _aloft(route: list) -> np.ndarray:
    """Route points in the air (home and touchdown are on the floor by design)."""
    return np.array([p for p in route if p[2] < -0.5])


def _clearance(world: World, points: np.ndarray) -> float:
    times = TIMES_S if world.spec.moving else [0.0]
    return min(float(world.distance_to_surface(points, t).min()) for t in times)


def test_every_world_has_a_mission() -> None:
    assert len(NAMES) >= 5
    for name in NAMES:
        assert (ROOT / "missions" / f"{name}.waypoints").is_file(), name


@pytest.mark.parametrize("name", NAMES)
def test_mission_is_well_formed(name: str) -> None:
    world = load_world(ROOT / "worlds" / f"{name}.yaml")
    items = read_wpl(ROOT / "missions" / f"{name}.waypoints")
    home = items[0]
    assert (home.x, home.y) == (round(world.home.lat_deg * 1e7), round(world.home.lon_deg * 1e7))
    assert home.z == pytest.approx(world.home.alt_m)
    assert items[1].command == mavlink.MAV_CMD_NAV_TAKEOFF
    assert items[-1].command == mavlink.MAV_CMD_NAV_LAND
    assert all(i.command == mavlink.MAV_CMD_NAV_WAYPOINT for i in items[2:-1])
    assert 1 <= len(items) - 3 <= 2
    assert all(i.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT for i in items[1:])
    # each leg fits the planner's 20 x 20 m state box, with room to spare
    aloft = _aloft(_route(name, world))
    for a, b in zip(aloft[:-1], aloft[1:]):
        assert np.abs(b[:2] - a[:2]).max() <= 18.0 and math.dist(a, b) <= 18.5


@pytest.mark.parametrize("name", NAMES)
def test_waypoints_are_clear_and_a_route_exists(name: str) -> None:
    world = load_world(ROOT / "worlds" / f"{name}.yaml")
    route = _route(name, world)
    assert _clearance(world, _aloft(route)) >= CLEARANCE_M
    best = optimum_path(world, route, DRONE_RADIUS_M)
    straight = sum(math.dist(a, b) for a, b in zip(route[:-1], route[1:]))
    if world.spec.obstacles:
        # the straight line is blocked: the planner has to go round something
        assert best.length_m > straight + 0.01
    assert best.length_m < 1.3 * straight


def test_walking_people_cross_the_mission_line() -> None:
    world = load_world(ROOT / "worlds" / "walking_people.yaml")
    aloft = _aloft(_route("walking_people", world))
    start, goal = aloft[0], aloft[-1]
    for person in world.spec.moving:
        path = np.array(person.path_ned)
        height = person.shape.size_m[2]
        assert -height < start[2] < 0.0  # flying at head height or lower
        assert start[0] < path[:, 0].min() and path[:, 0].max() < goal[0]
        assert path[:, 1].min() < -2.0 and path[:, 1].max() > 2.0


@pytest.mark.parametrize("name", NAMES)
def test_jittered_missions_stay_flyable(name: str) -> None:
    spec = load_world(ROOT / "worlds" / f"{name}.yaml").spec
    for seed in range(3):
        rng = np.random.default_rng(seed)
        world = World(jitter_world(spec, rng))
        route = jitter_mission(_route(name, world), rng)
        assert _clearance(world, _aloft(route)) >= CLEARANCE_M
        optimum_path(world, route, DRONE_RADIUS_M)
