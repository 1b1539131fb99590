"""Worlds of named kinds drawn from (kind, seed), each with its mission, checked usable.

A generated world is named `gen:KIND:SEED` and is the same world wherever that name is
used: its draws come from a generator seeded by the kind and seed alone. A draw that fails
the check (a leg outside `LEG_M`, a ceiling under `MIN_CEILING_M`, obstacles on the take-off
or landing spot, no optimum for the drone box) is drawn again with the next draw number, so
every name gives a usable world. The check's footprint is `SOLVE_RADIUS_M`, the half width
of the thesis's box: a world is kept when the box facing its way can fly it, whatever
footprint the planner checks today.

The kinds and the ranges they draw from are in `worldgen_kinds`. Worlds are written as the
world YAML and QGC WPL mission files a user would write (`write_generated`), with rigid
structures (a wall with its window, a corridor) marked as groups for the jitter.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from avoidd.config import Config, default_config
from avoidd.geo import GeoPoint, ned_to_geo
from avoidd.geometry import NED
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.wpl import write_wpl
from avoidd.sim.world import World
from avoidd.sim.world_file import WorldSpec
from avoidd.sim.world_write import write_world
from avoidd.sim.worldgen_kinds import DRAWS
from avoidd.sim.yardstick import best_route

KINDS = tuple(DRAWS)
PREFIX = "gen:"
HOME = GeoPoint(45.0628, 7.6590, 240.0)
LEG_M = (10.0, 25.0)  # the first leg's straight length: the 20 m state box, once or twice
MIN_CEILING_M = 2.5
SOLVE_RADIUS_M = 0.4
MAX_DRAWS = 200
_PAD_HALF_M = (0.4, 0.4, 0.25)  # the drone box over the take-off and landing spots
_MAV_FRAME_GLOBAL, _MAV_FRAME_GLOBAL_RELATIVE_ALT = 0, 3
_NAV_WAYPOINT, _NAV_LAND, _NAV_TAKEOFF = 16, 21, 22



@dataclass(frozen=True)
class Generated:
    kind: str
    seed: int
    spec: WorldSpec
    route: tuple[NED, ...]  # the take-off top, then each waypoint (NED from home)
    features: dict
    draw: int  # how many draws were refused before this one

    @property
    def name(self) -> str:
        return world_name(self.kind, self.seed)

    def mission(self) -> list[MissionItem]:
        return mission_items(self.route, self.spec.home)


def world_name(kind: str, seed: int) -> str:
    return f"{PREFIX}{kind}:{seed}"


def is_generated(name: str) -> bool:
    return name.startswith(PREFIX)


def parse_name(name: str) -> tuple[str, int]:
    """(kind, seed) of `gen:KIND:SEED`; ValueError naming what is wrong."""
    parts = name.split(":")
    if len(parts) != 3 or parts[0] + ":" != PREFIX:
        raise ValueError(f"{name!r}: a generated world is named gen:KIND:SEED")
    _, kind, seed = parts
    if kind not in DRAWS:
        raise ValueError(f"{name!r}: unknown kind {kind!r} (kinds: {', '.join(KINDS)})")
    if not seed.isdigit():
        raise ValueError(f"{name!r}: the seed must be a whole number >= 0, got {seed!r}")
    return kind, int(seed)


def generate(kind: str, seed: int) -> Generated:
    """The world `gen:kind:seed`: the first draw that passes `problem`."""
    if kind not in DRAWS:
        raise ValueError(f"unknown world kind {kind!r} (kinds: {', '.join(KINDS)})")
    config = default_config()
    last = ""
    for draw in range(MAX_DRAWS):
        rng = np.random.default_rng([zlib.crc32(kind.encode()), seed, draw])
        d = DRAWS[kind](rng)
        spec = WorldSpec(world_name(kind, seed), HOME, True, d.ceiling_m, tuple(d.obstacles),
                         tuple(d.moving))
        top = (0.0, 0.0, -round(d.cruise_m, 3))
        route = (top, (round(d.goal_ne[0], 3), round(d.goal_ne[1], 3), top[2]))
        last = problem(spec, route, config, SOLVE_RADIUS_M) or ""
        if not last:
            return Generated(kind, seed, spec, route, _plain(d.features), draw)
    raise RuntimeError(f"{world_name(kind, seed)}: no usable draw in {MAX_DRAWS}: {last}")


def problem(spec: WorldSpec, route: tuple[NED, ...] | list[NED], config: Config,
            radius_m: float | None = None) -> str | None:
    """Why the mission `route` (take-off top, waypoints) cannot be flown in `spec`, or None:
    the first leg's length, the ceiling, the take-off and landing spots, the optimum."""
    first = math.dist(route[0][:2], route[1][:2]) if len(route) > 1 else 0.0
    if not LEG_M[0] <= first <= LEG_M[1]:
        return f"first leg is {first:.1f} m, outside {LEG_M[0]:g}-{LEG_M[1]:g} m"
    cruise = max(-p[2] for p in route)
    low = altitude_problem(route, config)
    if low:
        return low
    if spec.ceiling_m is not None:
        if spec.ceiling_m < MIN_CEILING_M:
            return f"ceiling {spec.ceiling_m:g} m is under {MIN_CEILING_M:g} m"
        if cruise + _PAD_HALF_M[2] >= spec.ceiling_m:
            return f"the mission's {cruise:g} m puts the drone box into the {spec.ceiling_m:g} m " \
                   "ceiling"
    blocked = spot_problem(spec, route)
    if blocked:
        return blocked
    try:
        best_route(World(spec), list(route), config, radius_m)
    except ValueError as err:
        return f"no optimum: {err}"
    return None


def altitude_problem(route: tuple[NED, ...] | list[NED], config: Config) -> str | None:
    """A waypoint lower than the planner lets the drone box's centre go (`min_altitude_m`
    plus half the box): there the mission holds at its take-off top, saying nothing."""
    p = config.planning
    lowest = p.min_altitude_m + p.box_z_m / 2
    for i, point in enumerate(route):
        if -point[2] < lowest:
            return (f"waypoint {i} at {-point[2]:.2f} m is under the {lowest:.2f} m the planner "
                    f"flies the box's centre at (min_altitude_m + half box_z_m)")
    return None


def spot_problem(spec: WorldSpec, route: tuple[NED, ...] | list[NED]) -> str | None:
    """Whether a static obstacle stands over the take-off spot (under the first point) or
    the landing spot (under the last), where the vehicle climbs and descends in place."""
    static = World(replace(spec, moving=()))
    for label, point in (("take-off", route[0]), ("landing", route[-1])):
        for height in np.arange(0.3, -point[2] + 1e-9, 0.25):
            c = static.box_clearance(np.array([point[0], point[1], -height]),
                                     np.asarray(_PAD_HALF_M), 0.0, 0.0)
            if c <= 0.05:
                return f"the {label} spot at N {point[0]:.2f} E {point[1]:.2f} is not clear " \
                       f"at {height:.2f} m"
    return None


def mission_items(route: tuple[NED, ...] | list[NED], home: GeoPoint) -> list[MissionItem]:
    """Home, take-off to the first point's altitude, each waypoint, land at the last one: the
    items the shipped missions hold (altitudes relative to home)."""
    items = [MissionItem(0, _MAV_FRAME_GLOBAL, _NAV_WAYPOINT, x=round(home.lat_deg * 1e7),
                         y=round(home.lon_deg * 1e7), z=home.alt_m, current=1),
             MissionItem(1, _MAV_FRAME_GLOBAL_RELATIVE_ALT, _NAV_TAKEOFF, z=-route[0][2])]
    for n, e, d in route[1:]:
        p = ned_to_geo(home, n, e, 0.0)
        items.append(MissionItem(len(items), _MAV_FRAME_GLOBAL_RELATIVE_ALT, _NAV_WAYPOINT,
                                 x=round(p.lat_deg * 1e7), y=round(p.lon_deg * 1e7), z=-d))
    items.append(MissionItem(len(items), _MAV_FRAME_GLOBAL_RELATIVE_ALT, _NAV_LAND))
    return items


def file_stem(name: str) -> str:
    """A file name for a world name (`gen:window:3` -> `gen_window_3`)."""
    return name.replace(":", "_")


def write_generated(g: Generated, out_dir: str | Path) -> tuple[Path, Path]:
    """Write `g` as `<stem>.yaml` and `<stem>.waypoints` in `out_dir`; returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = file_stem(g.name)
    world, mission = out / f"{stem}.yaml", out / f"{stem}.waypoints"
    facts = ", ".join(f"{k} {_fact(v)}" for k, v in g.features.items())
    write_world(world, g.spec, f"{g.name}: generated by avoidd.sim.worldgen (draw {g.draw})\n"
                               f"{facts}")
    write_wpl(mission, g.mission())
    return world, mission


def _plain(value: object) -> object:
    """Features with numpy scalars made floats, so they print and compare plainly."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _fact(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.2f}"
    if isinstance(value, (list, tuple)):
        return "[" + " ".join(_fact(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + " ".join(f"{k} {_fact(v)}" for k, v in value.items()) + "}"
    return str(value)
