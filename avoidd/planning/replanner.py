"""Keep the current leg's path safe as the map changes: the planning service's whole logic.

Sans-I/O: the sequencer asks for a leg (`request`), reports where its reference and the
vehicle are (`progress`), map exports arrive (`on_map`), and `step(now)` does the pending
work and returns what changed. On every map update the remaining path is re-checked within a
look-ahead; blocked, or the vehicle strayed, means a new path from the current setpoint.
A fast safe path goes out first and a refined one may follow, so a replan never waits for the
optimiser. Each path also carries how far along it space is seen free, which caps the
vehicle's speed so it can always stop before unseen space. The same object runs inline in
the in-memory simulator and inside the planner process of the daemon.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from avoidd.cadence import Cadence
from avoidd.mapping.leaves_stream import parse_leaves
from avoidd.mapping.movers import CANDIDATE_YOUNG_S, MoverTracker, SweptBox
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.base import NED, Path, Planner, PlanningFailure
from avoidd.planning.collision import ROUNDING_M, Bounds, CollisionWorld
from avoidd.planning.compute import WallMeter
from avoidd.planning.mover_sweeps import Sweeps
from avoidd.planning.polyline import cut, length, point_at, project
from avoidd.planning.pose_noise import PoseNoise
from avoidd.planning.settings import PlannerSettings
from avoidd.planning.state_box import state_box

_PARTIAL_REPLAN_S = 1.0  # a path to an intermediate goal is extended this often
_GOAL_MATCH_M = 0.3
NEAR_MARGIN_M = 0.5
_NEAR_MIN_SPEED_M_S = 0.5
_COMMIT_S = 0.4  # a replan keeps this much flight of the current path (latency and turn)
_COMMIT_CLEAR_M = 0.6
# A path that starts too close to something and leaves it within this is its way out, not
# blocked (else every map re-plans the same way out and brakes the vehicle where it is).
_LEAVE_M = 0.3
# A leg's paths may leave the altitudes between its start and goal by this much through
# unseen space; farther up or down only through space seen free. The camera sees ahead, not
# above or below the vehicle: a climb into the unseen is a climb into a ceiling nobody saw.
_BAND_M = 0.5
# Short of where a path enters a mover's sweep the vehicle stops this far (the sweep is
# grown by the vehicle already); a vehicle inside one whose path does not leave it within
# this steps out (see avoidd.planning.mover_sweeps).
_YIELD_SHORT_M = 0.2
_LEAVE_SWEEP_M = 1.0
# Where something was seen to move, more may come from beside the camera's view: a mover that
# crosses the path is mapped only once within the camera's range and tracked a few maps
# later, and at full cruise the vehicle could no longer stop short of it. So after a mover
# was tracked the cruise is capped (ReplanSettings.mover_speed_m_s) for this long.
_MOVER_MEMORY_S = 20.0
# A blob new in the map and low enough to be a person (MoverTracker.candidates) is one until
# it has stood still for a while: the cruise is capped as for a mover while one is within
# the reach of someone walking this fast, until it is tracked and until the vehicle could
# stop from the capped speed, of the path ahead.
_CANDIDATE_WALK_M_S = 1.5
# Under 0.3 m of GPS noise the box facing its way (0.1 m of margin) touched a pole in the
# fault suite while the disc (0.27 m beside the airframe) flew clean.
_NOISE_SIGMAS = 2.0


@dataclass(frozen=True)
class ReplanSettings:
    planner: PlannerSettings
    lookahead_m: float = 12.0
    stray_m: float = 1.0
    max_accel_m_s2: float = 2.0
    cruise_speed_m_s: float = 3.0
    airframe_half_m: tuple[float, float, float] = (0.3, 0.3, 0.15)
    plan_budget_s: float = 0.08  # feasible stage (or the whole solve in thesis mode)
    predict_movers: bool = True  # yield to tracked movers (avoidd.planning.mover_sweeps)
    mover_speed_m_s: float = 2.0  # cruise cap for _MOVER_MEMORY_S after a mover was tracked

    @property
    def refine_budget_s(self) -> float:
        """The planner's own (planning.refine_budget_s): one value, not a second default."""
        return self.planner.refine_budget_s


@dataclass(frozen=True)
class PathUpdate:
    """A new path for leg `leg_id`. `final` is False when it ends at an intermediate goal;
    `map_t_s` is the map it was planned on (None without a map)."""

    leg_id: int
    path_id: int
    path: Path
    reason: str  # new | blocked | strayed | extended | refined | escape
    seen_free_m: float
    final: bool
    map_t_s: float | None
    compute_ms: float
    speed_cap_m_s: float = math.inf  # while movers are about (ReplanSettings.mover_speed_m_s)
    seen_t_s: float | None = None  # the map's newest frame (MapExport.seen_t_s)
    map_period_s: float | None = None  # between the maps planned on, lately (Cadence)


@dataclass(frozen=True)
class FreeUpdate:
    """Space along path `path_id` is seen free up to `seen_free_m` of arc length."""

    leg_id: int
    path_id: int
    seen_free_m: float
    map_t_s: float
    blocked: bool = False  # an obstacle is on the path: a new one is being planned
    yielding: bool = False  # the limit stops short of a mover's sweep
    speed_cap_m_s: float = math.inf  # while movers are about (ReplanSettings.mover_speed_m_s)
    seen_t_s: float | None = None  # the map's newest frame (MapExport.seen_t_s)
    map_period_s: float | None = None  # between the maps planned on, lately (Cadence)


@dataclass(frozen=True)
class PlanFailed:
    leg_id: int
    failure: PlanningFailure
    map_t_s: float | None


Update = PathUpdate | FreeUpdate | PlanFailed


@dataclass
class _Leg:
    leg_id: int
    goal: NED
    start: NED
    path: Path | None = None
    path_id: int = 0
    final: bool = False
    refine: bool = False
    refine_spent_s: float = 0.0  # on the current path, over refinements cut short
    failed: bool = False
    planned_s: float = -math.inf
    blocked_prefix: list[NED] | None = None  # a replan is due from the end of this


WorldBuilder = Callable[[MapExport, Bounds, np.ndarray, float], CollisionWorld]


class Replanner:
    def __init__(self, settings: ReplanSettings, planner: Planner, needs_map: bool = True,
                 build_world: WorldBuilder | None = None, meter: WallMeter | None = None) -> None:
        """`build_world(export, bounds, near_center, near_radius_m)`: the collision world of a
        map; CollisionWorld.from_export unless given (tests pass their own). `meter` says
        what compute time is (avoidd.planning.compute); the wall clock unless given."""
        self.settings = settings
        self.meter = meter or WallMeter()
        # Set by whoever runs the Replanner: true when new input waits, which cuts a
        # refinement short (a blocked path must not wait for an optimiser).
        self.interrupt: Callable[[], bool] | None = None
        self.planner = planner
        self.needs_map = needs_map
        self._build = build_world or self._collision_world
        self.world: CollisionWorld | None = None
        self._export: MapExport | None = None
        self._leg: _Leg | None = None
        self._reference: NED | None = None
        self._vehicle: NED | None = None
        self._speed = 0.0
        self._next_path_id = 1
        self._band: tuple[float, float] | None = None
        self.movers: MoverTracker | None = None  # made with the first map (its resolution)
        self.sweeps = Sweeps([], 0.0, 0.0)
        self.candidates = Sweeps([], 0.0, 0.0)  # new low blobs grown by a walker's reach
        self._mover_seen_s = -math.inf
        # What the world was built from shows the space as it was at its newest frame; how
        # often such maps come is measured here, where they are acted on (a planner short of
        # time skips maps, and the vehicle waits on the maps it plans on, not on those made).
        self._seen_t_s: float | None = None
        self.map_cadence = Cadence()
        self.world_ms: list[float] = []
        self.pose_noise = PoseNoise()

    # -- inputs --------------------------------------------------------------------------------

    def request(self, leg_id: int, start: NED, goal: NED) -> None:
        """Plan leg `leg_id` from `start` to `goal` (replacing any previous leg)."""
        self._leg = _Leg(leg_id, tuple(goal), tuple(start))
        self._reference = self._vehicle = tuple(start)

    def cancel(self) -> None:
        self._leg = None

    def progress(self, reference: NED, vehicle: NED, velocity: NED,
                 now: float | None = None) -> None:
        """`now` (any clock, seconds) lets the position's noise be measured (PoseNoise)."""
        self._reference, self._vehicle = tuple(reference), tuple(vehicle)
        self._speed = math.hypot(*velocity)
        if now is not None:
            self.pose_noise.update(now, vehicle, velocity)

    def on_map(self, export: MapExport) -> None:
        self._export = export

    @property
    def has_work(self) -> bool:
        """Something is waiting to be done by `step` for a leg: a map, a replan or a
        refinement (a map that came without a leg waits for one)."""
        leg = self._leg
        return leg is not None and (self._export is not None or leg.blocked_prefix is not None
                                    or leg.refine or leg.path is None)

    def close(self) -> None:
        """Drop the world and the planner (OMPL objects) so nothing outlives the process."""
        self.world = None
        self._leg = None
        close = getattr(self.planner, "close", None)
        if close is not None:
            close()

    # -- work ----------------------------------------------------------------------------------

    def step(self, now: float) -> list[Update]:
        """Do what is pending: rebuild the world from a new map, re-check or plan the leg,
        refine a fresh path. `now` only paces the extension of partial paths."""
        fresh_map = self._export is not None
        leg = self._leg
        if leg is None:  # the newest map is kept: a leg asked for after a hold plans on it
            return []
        if fresh_map:
            self._build_world(leg)
        if self.needs_map and self.world is None:
            return []
        if leg.path is None:
            if leg.failed and not fresh_map:
                return []
            here = self._vehicle or leg.start
            if leg.failed and self.sweeps and self.sweeps.inside(np.asarray(here))[0]:
                update = self._escape(leg, here, now)  # holding in a mover's way
                if update:
                    return update
            return self._plan(leg, "new", now)
        if leg.blocked_prefix is not None:
            prefix, leg.blocked_prefix = leg.blocked_prefix, None
            return self._plan(leg, "blocked", now, prefix=prefix)
        if fresh_map or not leg.final:
            update = self._recheck(leg, now, fresh_map)
            if update:
                return update
        if leg.refine:
            leg.refine = False
            return self._refine(leg)
        return []

    def _build_world(self, leg: _Leg) -> None:
        export, self._export = self._export, None
        assert export is not None
        s = self.settings
        here = self._vehicle or leg.start
        bounds = state_box(self._reference or here, leg.goal, s.planner)
        # Unseen space is ruled out where the vehicle could be before it can stop: the speed
        # cap along the path (seen_free_m) keeps that true as it speeds up again.
        speed = max(self._speed, _NEAR_MIN_SPEED_M_S)
        near = speed * speed / (2.0 * s.max_accel_m_s2) + NEAR_MARGIN_M
        downs = (leg.start[2], leg.goal[2])
        self._band = (min(downs) - _BAND_M, max(downs) + _BAND_M)
        started = self.meter.now()
        self.world = self._build(export, bounds, np.asarray(here, float), near)
        self.world_ms.append((self.meter.now() - started) * 1000.0)
        self._seen_t_s = export.t_s if export.seen_t_s is None else export.seen_t_s
        self.map_cadence.seen(self._seen_t_s)

    def _collision_world(self, export: MapExport, bounds: Bounds, near_center: np.ndarray,
                         near_radius_m: float) -> CollisionWorld:
        """The drone box facing along the path (`oriented`), or at any yaw the disc it
        sweeps (`round_xy`), of the yaw-free half extents' radius; unseen space ruled out
        above and below the leg's altitude band (see _BAND_M)."""
        s = self.settings
        oriented = s.planner.footprint == "oriented" and self._noise_fits()
        half = (np.asarray(s.planner.box_size_m) / 2 if oriented
                else np.asarray(s.planner.half_extents_yawfree))
        leaves = parse_leaves(export)
        airframe = _yawfree(s.airframe_half_m)
        if s.predict_movers:
            if self.movers is None or self.movers.resolution_m != export.resolution_m:
                self.movers = MoverTracker(export.resolution_m)
            self.movers.update(leaves.first[leaves.occupied], leaves.size[leaves.occupied],
                               export.t_s, leaves.first[~leaves.occupied],
                               leaves.size[~leaves.occupied])
            self.sweeps = Sweeps(self.movers.swept_boxes(export.t_s), float(airframe[0]),
                                 float(airframe[2]))
            if self.movers.movers:
                self._mover_seen_s = export.t_s
            self.candidates = self._candidate_sweeps(export.t_s, float(airframe[0]))
        return CollisionWorld.from_export(
            export, leaves=leaves,
            bounds=bounds, half_extents=half,
            near_half_extents=airframe, near_center=near_center,
            near_radius_m=near_radius_m, check_step_m=s.planner.check_step_m, meter=self.meter,
            round_xy=True, oriented=oriented, band_down_m=self._band,
            rounding_m=min(ROUNDING_M, s.planner.margin_m))

    def _noise_fits(self) -> bool:
        """The box facing its way leaves `margin_m` beside the airframe: the position's
        noise must fit in it (`_NOISE_SIGMAS` standard deviations), or the real airframe
        is where nothing was checked; otherwise the disc swept at any yaw, wider by its
        diagonal, is checked."""
        return _NOISE_SIGMAS * self.pose_noise.std_m <= self.settings.planner.margin_m

    def _recheck(self, leg: _Leg, now: float, fresh_map: bool) -> list[Update]:
        assert leg.path is not None
        s = self.settings
        points = leg.path.points
        s_ref, _ = project(points, self._reference or leg.start)
        # The reference leads the vehicle along the path; off the path is what counts.
        _, off = project(cut(points, max(0.0, s_ref - s.stray_m * 4)), self._vehicle or
                         leg.start)
        if off > s.stray_m:
            return self._plan(leg, "strayed", now, start=self._vehicle)
        if not leg.final and now - leg.planned_s >= _PARTIAL_REPLAN_S:
            return self._plan(leg, "extended", now, keep_on_failure=True,
                              prefix=self._committed(points, s_ref))
        if not fresh_map or self.world is None:
            return []
        remaining = cut(points, s_ref)
        world = self.world.for_path(leg.path)
        blocked = world.first_blocked_m(remaining, max_m=s.lookahead_m, leave_m=_LEAVE_M)
        # What blocks it is a mover, which will have walked on by the time the vehicle got
        # round it: wait short of it (below) instead of a detour.
        if blocked is not None and self.sweeps and \
                self.sweeps.inside(np.asarray(point_at(remaining, blocked)))[0]:
            mover_block, blocked = blocked, None
        else:
            mover_block = None
        if blocked is not None:
            brake = FreeUpdate(leg.leg_id, leg.path_id, s_ref + max(0.0, blocked - 0.3),
                               self._map_t(), blocked=True, **self._pace())
            # The brake goes out now; the new path is planned on the next step, so the
            # vehicle slows while the planner works instead of after.
            leg.blocked_prefix = self._committed(points, s_ref, blocked)
            return [brake]
        # A step out of a mover's way may go where the camera never looked (see
        # mover_sweeps.Sweeps.escape): only what is occupied stops it.
        free = (length(remaining) if leg.path.source == "escape"
                else world.seen_free_m(remaining))
        yielding = False
        if self.sweeps:
            here = self._vehicle or leg.start
            if leg.path.source != "escape" and self.sweeps.inside(np.asarray(here))[0] and \
                    not self.sweeps.leaves_within(remaining, _LEAVE_SWEEP_M):
                update = self._escape(leg, here, now)
                if update:
                    return update
            free, yielding = self._short_of_movers(remaining, free, mover_block)
        return [FreeUpdate(leg.leg_id, leg.path_id, s_ref + free, self._map_t(),
                           yielding=yielding, speed_cap_m_s=self._speed_cap(remaining),
                           **self._pace())]

    def _short_of_movers(self, points: tuple[NED, ...] | list[NED], free_m: float,
                         mover_at_m: float | None = None) -> tuple[float, bool]:
        """`free_m` (arc length along `points`) cut to stop _YIELD_SHORT_M short of where
        they enter a mover's sweep, or of `mover_at_m` (a mover's own voxels on them); and
        whether that cut it."""
        entry = self.sweeps.first_entry_m(points, self.settings.lookahead_m)
        if mover_at_m is not None:
            entry = mover_at_m if entry is None else min(entry, mover_at_m)
        if entry is None or entry - _YIELD_SHORT_M >= free_m:
            return free_m, False
        return max(0.0, entry - _YIELD_SHORT_M), True

    def _speed_cap(self, ahead: tuple[NED, ...] | list[NED]) -> float:
        """The cruise cap while movers are about (see _MOVER_MEMORY_S), or may be near the
        path `ahead` (see _CANDIDATE_WALK_M_S)."""
        t = self._map_t()
        if t is not None and t - self._mover_seen_s <= _MOVER_MEMORY_S:
            return self.settings.mover_speed_m_s
        if self.candidates and self.candidates.touches(ahead, self.settings.lookahead_m):
            return self.settings.mover_speed_m_s
        return math.inf

    def _candidate_sweeps(self, t_s: float, radius_m: float) -> Sweeps:
        """The tracker's candidates (MoverTracker.candidates) at map time `t_s`, each grown
        by the vehicle's `radius_m` and by how far someone there could walk before it is
        tracked and the vehicle has stopped from the capped speed."""
        s = self.settings
        stop_s = min(s.mover_speed_m_s, s.cruise_speed_m_s) / s.max_accel_m_s2
        reach = _CANDIDATE_WALK_M_S * (CANDIDATE_YOUNG_S + stop_s)
        boxes = [] if self.movers is None else self.movers.candidates(t_s)
        return Sweeps([SweptBox(0, lo[None], hi[None], (-math.inf, math.inf), np.zeros(2))
                       for lo, hi in boxes], radius_m + reach, 0.0)

    def _escape(self, leg: _Leg, here: NED, now: float) -> list[Update]:
        """Out of a mover's way: straight to the nearest point outside every sweep, a path
        that is not final (the leg is extended from there once the mover has passed)."""
        assert self.world is not None
        started = self.meter.now()
        out = self.sweeps.escape(here, self.world)
        if out is None:
            return []
        path = Path((tuple(here), out), source="escape", yaw_free=True)
        leg.planned_s, leg.refine, leg.failed = now, False, False
        return [self._install(leg, path, "escape", (self.meter.now() - started) * 1000.0)]

    def _committed(self, points: tuple[NED, ...], s_ref: float,
                   blocked_m: float | None = None) -> list[NED]:
        """The stretch of the current path the vehicle keeps flying while the new one is
        planned, from the reference on: what the speed covers in `_COMMIT_S`, never closer
        than `_COMMIT_CLEAR_M` to what blocks it. A new path that began at the reference
        could start behind a vehicle that kept moving, or turn where it cannot."""
        ahead = self._speed * _COMMIT_S
        if blocked_m is not None:
            ahead = min(ahead, blocked_m - _COMMIT_CLEAR_M)
        if ahead <= 0.05:
            return [point_at(points, s_ref)]
        return cut(points, s_ref)[:1] + _between(points, s_ref, s_ref + ahead)

    def _plan(self, leg: _Leg, reason: str, now: float, start: NED | None = None,
              keep_on_failure: bool = False, prefix: list[NED] | None = None) -> list[Update]:
        if prefix is None:
            prefix = [tuple(start or self._reference or leg.start)]
        started = self.meter.now()
        result = self.planner.plan(prefix[-1], leg.goal, self.world,
                                   self.settings.plan_budget_s)
        if not isinstance(result, PlanningFailure) and len(prefix) > 1:
            result = Path(tuple(prefix[:-1]) + result.points, source=result.source,
                          compute_ms=result.compute_ms, yaw_free=result.yaw_free)
        compute_ms = (self.meter.now() - started) * 1000.0
        leg.planned_s = now
        if isinstance(result, PlanningFailure):
            if keep_on_failure and leg.path is not None:
                return []
            leg.path = None
            leg.failed = True
            return [PlanFailed(leg.leg_id, result, self._map_t())]
        leg.failed = False
        if keep_on_failure and leg.path is not None and \
                math.dist(result.goal, leg.goal) >= math.dist(leg.path.goal, leg.goal) - 0.5:
            return []  # extending got no closer to the goal: keep flying the current path
        leg.refine = result.source not in ("straight", self.planner.name)
        leg.refine_spent_s = 0.0
        return [self._install(leg, result, reason, compute_ms)]

    def _refine(self, leg: _Leg) -> list[Update]:
        """A shorter path from the committed point on, which the vehicle has not reached."""
        assert leg.path is not None
        started = self.meter.now()
        points = leg.path.points
        s_ref, _ = project(points, self._reference or leg.start)
        prefix = self._committed(points, s_ref)
        s_commit = s_ref + length(prefix)
        tail = Path(tuple(cut(points, s_commit)), source=leg.path.source,
                    yaw_free=leg.path.yaw_free)
        left = self.settings.refine_budget_s - leg.refine_spent_s
        world = self.world.for_path(tail) if self.world is not None else None
        better = self.planner.refine(tail, world, left, stop=self.interrupt)
        leg.refine_spent_s += self.meter.now() - started
        if better is None:
            # Cut short by a new map: try again once that map is dealt with, within the
            # budget left (a refinement is a fresh solve, so little is lost).
            leg.refine = (self.interrupt is not None and self.interrupt()
                          and leg.refine_spent_s < 0.75 * self.settings.refine_budget_s)
            return []
        path = Path(tuple(prefix[:-1]) + better.points, source=better.source,
                    yaw_free=better.yaw_free)
        return [self._install(leg, path, "refined", (self.meter.now() - started) * 1e3)]

    def _install(self, leg: _Leg, path: Path, reason: str, compute_ms: float) -> PathUpdate:
        leg.path = path
        leg.path_id = self._next_path_id
        self._next_path_id += 1
        # A goal repaired out of an obstacle counts as reached where the repair put it.
        leg.final = math.dist(path.goal, leg.goal) <= max(
            _GOAL_MATCH_M, self.settings.planner.repair_radius_m + _GOAL_MATCH_M)
        if self.world is None:
            free = math.inf
        elif path.source == "escape":  # see _recheck
            free = path.length_m
        else:
            free = self.world.for_path(path).seen_free_m(path.points)
        if self.sweeps and path.source != "escape":
            free, _ = self._short_of_movers(path.points, free)
        return PathUpdate(leg.leg_id, leg.path_id, path, reason, free, leg.final,
                          self._map_t(), compute_ms, self._speed_cap(path.points),
                          **self._pace())

    def _map_t(self) -> float | None:
        return self.world.map_t_s if self.world is not None else None

    def _pace(self) -> dict[str, float | None]:
        """How old the world's map is and how often maps come, for the speed cap that
        follows them (avoidd.mission.map_cap); none without a map."""
        if self.world is None:
            return {}
        return {"seen_t_s": self._seen_t_s, "map_period_s": self.map_cadence.period_s}


def _between(points: tuple[NED, ...], s0: float, s1: float) -> list[NED]:
    """The polyline's vertices strictly between arc lengths s0 and s1, then the point at
    s1 (its start, at s0, is left to the caller)."""
    out: list[NED] = []
    walked = 0.0
    for a, b in zip(points, points[1:]):
        walked += math.dist(a, b)
        if s0 < walked < s1:
            out.append(tuple(b))
    return out + [point_at(points, s1)]


def _yawfree(half: tuple[float, float, float]) -> np.ndarray:
    """Half extents of a box's footprint over every yaw (the drone turns along its path)."""
    r = math.hypot(half[0], half[1])
    return np.array([r, r, half[2]])
