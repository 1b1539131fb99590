"""One scenario run: a world and its mission, varied by a seed, flown in memory with the
simulated camera, perception and planning on board, then judged against the true world.

A scenario's world is a shipped one by name (`WORLDS`), a generated one (`gen:KIND:SEED`,
see `worldgen`), or a world file with its mission file. The scenario suite
(bench/scenarios.py) and the avoidance tests both fly through here, so a test's flight is
exactly a suite run. Seeds vary the obstacles (see `jitter`: rigid groups move as one, which
also moves the start relative to them), the goal, GPS noise and wind. A generated world's
variation is checked as the world was (`worldgen.problem`, for the footprint the optimum
is judged with) and drawn again if it fails.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avoidd.config import Config, default_config
from avoidd.geo import GeoPoint, geo_to_ned, ned_to_geo
from avoidd.mavlink.mission_items import GLOBAL_FRAMES, MissionItem
from avoidd.mission.wpl import read_wpl
from avoidd.sensing.recording import Recorder
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import Clearance, clearance, track_length_m
from avoidd.sim.flyaway import max_deviation, stopping_m
from avoidd.sim.in_memory import Flight, FlightError, make_flight
from avoidd.sim.jitter import jitter_world
from avoidd.sim.options import SimOptions
from avoidd.sim.reaction import reaction_times_s, unseen_contacts
from avoidd.sim.route import mission_route
from avoidd.sim.track import TrackSample
from avoidd.sim.world import World
from avoidd.sim.world_file import WorldSpec, parse_world_file
from avoidd.sim.worldgen import (
    generate,
    is_generated,
    parse_name,
    problem,
)
from avoidd.sim.yardstick import best_route, optimum_radius_m

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ("single_obstacle", "walking_people", "dense_field", "narrow_corridor",
          "factory_line")
_NAV_WAYPOINT = 16
_LEFT_TOP_M = 0.3  # a vehicle this far sideways from its take-off top is on its first leg
_ARRIVED_M = 0.5  # ... and this close to the last waypoint has flown the mission
_JITTER_DRAWS = 20  # variations of a generated world tried before flying it unvaried
CAMERA_FPS = 15.0  # the suite's camera, at scenario_config's resolution


class ScenarioError(ValueError):
    """A scenario whose world or mission cannot be found or read; one line naming it."""


# A mission the daemon gave up to the pilot ends, unfinished, this long after it said so.
PILOT_AFTER_S = 5.0


@dataclass(frozen=True)
class Scenario:
    world: str  # a shipped name, gen:KIND:SEED, or a world file's path
    seed: int
    mode: str = "smooth"  # smooth | thesis
    obstacle_jitter_m: float = 0.3
    goal_jitter_m: float = 0.5
    noise: bool = True  # GPS noise and wind, varied by the seed
    mission: str | None = None  # a world file's mission; default: its .waypoints beside it

    @property
    def label(self) -> str:
        """The world's short name: a file's stem, else the name as given."""
        return self.world if self.world in WORLDS or is_generated(self.world) \
            else Path(self.world).stem

    @property
    def group(self) -> str:
        """What the suite's summary groups by: `gen:KIND` for generated worlds."""
        return self.world.rsplit(":", 1)[0] if is_generated(self.world) else self.label


@dataclass
class RunResult:
    scenario: Scenario
    finished: bool
    collided: bool
    min_clearance_m: float
    flown_m: float
    optimum_m: float
    mission_s: float
    replans: int
    failures: int
    latencies_ms: list[float]
    brake_latencies_ms: list[float]
    reactions_ms: list[float]  # to movers that came close (avoidd.sim.reaction)
    # Movers touched that the camera had in view shortly before, and that it had not.
    contacts_seen: int
    contacts_unseen: int
    cpu_s: float
    wall_s: float
    sim_s: float
    texts: list[str]
    track: list[TrackSample] = field(repr=False)
    paths: list[tuple[float, tuple, str]] = field(repr=False)
    waypoints: list[tuple[float, float, float]] = field(repr=False)
    optimum_points: list[tuple[float, float, float]] = field(repr=False)
    world: World = field(repr=False)
    error: str = ""
    # Time from the take-off top to the goal over the optimum flown at the cruise speed
    # (guidance.cruise_speed_m_s): 1.0 is the optimum at cruise, never reachable exactly.
    time_ratio: float = math.nan
    # The true track's furthest from the mission route and every planned path, and the
    # stopping distance at the flight's top speed (avoidd.sim.flyaway): past it, a fly-away.
    max_deviation_m: float = math.nan
    corridor_m: float = math.nan
    top_speed_m_s: float = math.nan  # the true vehicle's fastest over the ground, in the air

    @property
    def flyaway(self) -> bool:
        return self.max_deviation_m > self.corridor_m

    @property
    def path_ratio(self) -> float:
        return self.flown_m / self.optimum_m if self.optimum_m > 0 else math.nan

    @property
    def replan_p95_ms(self) -> float:
        return p95(self.latencies_ms)


def scenario_config(mode: str, base: Config | None = None) -> Config:
    """The daemon's config for a suite run: the shipped defaults in `mode`, and the D435's
    640x360 mode (fewer pixels to render; the pipeline decimates to 320x180 anyway)."""
    config = base or default_config()
    camera = dataclasses.replace(config.camera, width=640, height=360, fx=320.0, fy=320.0,
                                 cx=320.0, cy=180.0)
    return dataclasses.replace(config, camera=camera,
                               guidance=dataclasses.replace(config.guidance, mode=mode))


def scenario_options(scenario: Scenario, home: GeoPoint,
                     cruise_m_s: float | None = None) -> SimOptions:
    """The simulated vehicle for `scenario`: GPS noise and wind by its seed, and an
    autopilot speed limit (WPNAV_SPEED) at least the daemon's `cruise_m_s`, as an
    integrator flying faster than the default 5 m/s sets it."""
    seed = scenario.seed
    limit = max(SimOptions.max_speed_xy_m_s, cruise_m_s or 0.0)
    if not scenario.noise:
        return SimOptions(home=home, ekf_ready_s=2.0, track_rate_hz=50.0, seed=seed,
                          max_speed_xy_m_s=limit)
    return SimOptions(home=home, ekf_ready_s=2.0, position_noise_m=0.02 * (seed % 3),
                      wind_speed_m_s=1.0 * (seed % 4), wind_from_deg=(67.0 * seed) % 360,
                      gust_m_s=0.3 * (seed % 4), track_rate_hz=50.0, seed=seed,
                      max_speed_xy_m_s=limit)


def load_scenario(scenario: Scenario, config: Config | None = None
                  ) -> tuple[World, list[MissionItem]]:
    """The world and mission of `scenario`, varied by its seed (seed 0 of a world with no
    jitter asked for is the shipped layout). A generated world's variation must leave a
    route for the footprint `config`'s optimum is judged with (`optimum_radius_m`)."""
    spec, items = scenario_source(scenario)
    config = config or default_config()
    draws = _JITTER_DRAWS if is_generated(scenario.world) else 1
    for draw in range(draws):
        rng = np.random.default_rng(1000 + scenario.seed if draw == 0
                                    else [1000 + scenario.seed, draw])
        varied = jitter_world(spec, rng, scenario.obstacle_jitter_m)
        moved = _jitter_goal(items, spec.home, rng, scenario.goal_jitter_m)
        if draws == 1 or _usable(varied, moved, config):
            return World(varied), moved
    return World(spec), items


def scenario_source(scenario: Scenario) -> tuple[WorldSpec, list[MissionItem]]:
    """The unvaried world and mission of `scenario`; ScenarioError names what is missing."""
    name = scenario.world
    try:
        if is_generated(name):
            g = generate(*parse_name(name))
            return g.spec, g.mission()
        if name in WORLDS:
            return (parse_world_file(ROOT / "worlds" / f"{name}.yaml"),
                    read_wpl(ROOT / "missions" / f"{name}.waypoints"))
        path = Path(name)
        if path.suffix not in (".yaml", ".yml"):
            raise ScenarioError(f"world {name!r}: not a shipped world ({', '.join(WORLDS)}), "
                                "gen:KIND:SEED, or a .yaml world file")
        mission = Path(scenario.mission) if scenario.mission else path.with_suffix(".waypoints")
        return parse_world_file(path), read_wpl(mission)
    except ScenarioError:
        raise
    except (ValueError, OSError) as err:
        raise ScenarioError(str(err).splitlines()[0]) from err


def _usable(spec: WorldSpec, items: list[MissionItem], config: Config) -> bool:
    legs = _flown_legs(mission_route(items, spec.home))
    return problem(spec, legs, config, optimum_radius_m(config)) is None


def _jitter_goal(items: list[MissionItem], home: GeoPoint, rng: np.random.Generator,
                 radius_m: float) -> list[MissionItem]:
    """The last waypoint moved horizontally by up to `radius_m` (uniform over a disc)."""
    last = max((i for i, it in enumerate(items)
                if it.command == _NAV_WAYPOINT and it.frame in GLOBAL_FRAMES and it.seq > 0),
               default=None)
    if last is None or radius_m <= 0:
        return items
    r, a = radius_m * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
    item = items[last]
    n, e, _ = geo_to_ned(home, GeoPoint(item.lat_deg, item.lon_deg, home.alt_m))
    moved = ned_to_geo(home, n + r * math.cos(a), e + r * math.sin(a), 0.0)
    out = list(items)
    out[last] = dataclasses.replace(item, x=round(moved.lat_deg * 1e7),
                                    y=round(moved.lon_deg * 1e7))
    return out


def run_scenario(scenario: Scenario, *, config: Config | None = None,
                 camera_fps: float = CAMERA_FPS, timeout_s: float = 240.0,
                 compute: str = "model", recorder: Recorder | None = None) -> RunResult:
    """Fly `scenario` to the end (or `timeout_s` of simulated time) and judge it. `compute`
    and `recorder` as for make_flight: "model" repeats exactly, "wall" measures this
    machine."""
    config = scenario_config(scenario.mode, config)
    world, items = load_scenario(scenario, config)
    options = scenario_options(scenario, world.spec.home, config.guidance.cruise_speed_m_s)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    flight = make_flight(config=config, options=options, world=world, camera_fps=camera_fps,
                         compute=compute, recorder=recorder)
    error = ""
    try:
        flight.upload(items)
        flight.start()
        flight.fly_to_end(timeout_s, pilot_after_s=PILOT_AFTER_S)
    except FlightError as err:
        error = str(err)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    return judge(scenario, flight, items, config, error, cpu, wall)


@dataclass(frozen=True)
class TrackVerdict:
    """What a true track says about a mission flown in a true world, whichever vehicle flew
    it: this simulator's or another's (ArduPilot SITL, bench/sitl.py)."""

    clearance: Clearance
    legs: list[tuple[float, float, float]]  # the mission's horizontal part (_flown_legs)
    flown_m: float
    mission_s: float
    optimum_m: float  # NaN: the true world leaves no route
    optimum_points: list[tuple[float, float, float]]

    @property
    def path_ratio(self) -> float:
        return self.flown_m / self.optimum_m if self.optimum_m > 0 else math.nan


def judge_track(track: list[TrackSample], world: World, items: list[MissionItem],
                home: GeoPoint, config: Config) -> TrackVerdict:
    """Clearance of the airframe along `track` against `world`, and the flown length and
    time against the optimum for the mission `items` (NED about `home`)."""
    seen = clearance(track, world, airframe_half_m(config))
    legs = _flown_legs(mission_route(items, home))
    try:
        optimum = best_route(world, legs, config)
        optimum_m, optimum_points = optimum.length_m, list(optimum.points)
    except ValueError:
        optimum_m, optimum_points = math.nan, []
    flown_m, mission_s = flown(track, legs)
    return TrackVerdict(seen, legs, flown_m, mission_s, optimum_m, optimum_points)


def judge(scenario: Scenario, flight: Flight, items: list[MissionItem], config: Config,
          error: str, cpu_s: float, wall_s: float) -> RunResult:
    world = flight.world
    assert world is not None
    track = list(flight.sim.track)
    verdict = judge_track(track, world, items, flight.sim.options.home, config)
    seen, legs = verdict.clearance, verdict.legs
    flown_m, mission_s = verdict.flown_m, verdict.mission_s
    optimum_m, optimum_points = verdict.optimum_m, verdict.optimum_points
    log = flight.log
    replans_s = [t for t, _, reason in log.paths if reason in ("blocked", "strayed", "escape")]
    cam = config.camera
    fov = (math.atan2(cam.width / 2, cam.fx), math.atan2(cam.height / 2, cam.fy))
    reactions = reaction_times_s(
        track, world, sorted(log.brakes_s + replans_s), config.perception.max_depth_m, fov,
        airframe_half_m(config)[1])
    in_air = [s for s in track if s.armed and not s.landed]
    deviation = max_deviation(
        [(s.t_s, (s.north_m, s.east_m, s.down_m), True) for s in in_air[::2]],
        mission_route(items, flight.sim.options.home), log.paths)
    top = max((math.hypot(s.vn_m_s, s.ve_m_s) for s in in_air), default=0.0)
    at_cruise_s = optimum_m / config.guidance.cruise_speed_m_s
    time_ratio = from_top_s(track, legs) / at_cruise_s if optimum_m > 0 else math.nan
    contacts = (0, 0)
    if seen.collided and world.spec.moving:
        half = np.asarray(airframe_half_m(config), float)
        contacts = unseen_contacts(
            track, world, lambda s, name: world.mover_clearance(
                np.array([s.north_m, s.east_m, s.down_m]), half, s.yaw_rad, s.t_s, name),
            config.perception.max_depth_m, fov)
    return RunResult(
        scenario=scenario, finished=not error, collided=seen.collided,
        min_clearance_m=seen.min_m, flown_m=flown_m, optimum_m=optimum_m,
        mission_s=mission_s, replans=log.replans, failures=log.failures,
        latencies_ms=[x * 1000.0 for x in log.latencies_s],
        brake_latencies_ms=[x * 1000.0 for x in log.brake_latencies_s],
        reactions_ms=[x * 1000.0 for x in reactions], contacts_seen=contacts[0],
        contacts_unseen=contacts[1], cpu_s=cpu_s, wall_s=wall_s,
        sim_s=flight.harness.now, texts=flight.texts(), track=track, paths=list(log.paths),
        waypoints=legs, optimum_points=optimum_points, world=world, error=error,
        time_ratio=time_ratio, max_deviation_m=deviation,
        corridor_m=stopping_m(top, config, flight.sim.options), top_speed_m_s=top)


def _flown_legs(route: list) -> list[tuple[float, float, float]]:
    """The horizontal part of the mission: from the take-off top to the last waypoint
    (home and the touchdown are left out; a climb in place is not a leg)."""
    pts = [tuple(map(float, p)) for p in route]
    inner = pts[1:-1] if len(pts) > 2 else pts
    return inner or pts


def flown(track: list[TrackSample], legs: list) -> tuple[float, float]:
    """(length flown from the take-off top to the last waypoint, climbs and dips counted as
    in the optimum, seconds from arming to arriving there).

    The optimum starts at the take-off top, so the flown length does too: it starts at the
    sample nearest that top before the vehicle leaves it sideways (by `_LEFT_TOP_M`), and it
    ends at the first sample within `_ARRIVED_M` of the last waypoint. The straight gaps
    from the top to the first sample and from the last one to the waypoint are added, so
    the length is that of a route from point to point, as the optimum's is."""
    span = _flown_span(track, legs)
    if span is None:
        return math.nan, math.nan
    armed, start, end, gaps = span
    length = gaps + track_length_m(track[start:end + 1])
    return length, track[end].t_s - track[armed].t_s


def from_top_s(track: list[TrackSample], legs: list) -> float:
    """Seconds from the take-off top to arriving at the last waypoint (as `flown` places
    both): the time the optimum's length is flown in, without the climb."""
    span = _flown_span(track, legs)
    return math.nan if span is None else track[span[2]].t_s - track[span[1]].t_s


def _flown_span(track: list[TrackSample], legs: list) -> tuple[int, int, int, float] | None:
    """(armed, take-off top, arrival) sample indices and the straight gaps' length from the
    top to its sample and from the arrival's sample to the waypoint; None without a track
    or legs."""
    if not track or len(legs) < 2:
        return None
    pos = np.array([(s.north_m, s.east_m, s.down_m) for s in track])
    first, last = np.asarray(legs[0], float), np.asarray(legs[-1], float)
    armed = next((i for i, s in enumerate(track) if s.armed), 0)
    left = np.nonzero(np.linalg.norm(pos[armed:, :2] - first[:2], axis=1) > _LEFT_TOP_M)[0]
    climb = pos[armed:armed + (int(left[0]) + 1 if len(left) else len(pos) - armed)]
    start = armed + int(np.argmin(np.linalg.norm(climb - first, axis=1)))
    d_last = np.linalg.norm(pos[start:] - last, axis=1)
    near = np.nonzero(d_last <= _ARRIVED_M)[0]
    end = start + (int(near[0]) if len(near) else int(np.argmin(d_last)))
    gaps = float(np.linalg.norm(pos[start] - first)) + float(d_last[end - start])
    return armed, start, end, gaps


def p95(values: list[float]) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(0.95 * len(ordered)) - 1)]


def median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan
