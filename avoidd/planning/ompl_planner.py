"""OMPL's sampling planners behind the Planner interface, staged for a fast first path.

Staged (the default): the straight line when it is valid; else a grid search (grid_search),
shortcut and smoothed; only where both fail, RRTConnect for `feasible_budget_s`, simplified
and smoothed; else the configured planner with what is left. Each stage runs first with
obstacles grown by a voxel (CollisionWorld.padded), so that depth noise on the next maps
does not block the new path, then on the true box where that finds nothing or a long way
round; the bounded stages on both before any sampling.
`refine` later runs the configured optimising planner (InformedRRT*, BIT*, AORRTC) and keeps
its path only when it is clearly shorter. Thesis mode (`staged=False`) runs the configured
planner alone for the whole budget and returns its raw path, for comparison with the thesis.

Every OMPL object is built per call and dropped after it: C++ objects that hold Python ones
(the validity callback, the motion validator) and are held by Python form reference cycles,
which nanobind reports as leaks at exit.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from avoidd.planning import ompl_log
from avoidd.planning.base import NED, FailureKind, Path, PlanningFailure
from avoidd.planning.collision import CollisionWorld
from avoidd.planning.compute import WallMeter
from avoidd.planning.grid_search import UNSEEN_COST, grid_path
from avoidd.planning.settings import OMPL_PLANNERS, PlannerSettings
from avoidd.planning.smoothing import smooth
from avoidd.planning.state_box import intermediate_goal
from avoidd.planning.turn_room import give_turns_room

# Time OMPL's simplifier may take after a first path (it always makes one pass).
_SIMPLIFY_S = 0.01
# A refined path replaces the current one only when shorter by more than this fraction.
_REFINE_GAIN = 0.02
_SAME_POINT_M = 1e-6
_NOTHING_TO_REFINE_M = 0.01
_FEASIBLE_TRIES = 4
_MIN_TRY_S = 0.005
_EXTRA_TRIES_S = 0.03
# RRTConnect's longest extension in the feasible stage: near the vehicle only a thin shell of
# seen-free space may be valid, and long extensions out of it mostly fail (2 m found a
# first path in the dense field twice as often as 4 m within 80 ms).
_FEASIBLE_RANGE_M = 2.0
# A path with the spare voxel this much longer than the straight line is compared with one
# planned without it.
_DETOUR = 1.2
# Steps the grid search on single cells may take (priced like 30 ms of compute; see
# avoidd.planning.compute.EDGE_S): a 20 x 20 x 4 m box with one wall takes about 6.5 M.
_FINE_STEPS = 12_000_000
# How far a start inside the grown obstacles may step out of them (a voxel and a half).
_STEP_OUT_M = 0.15


class _SegmentCheck(ob.MotionValidator):
    """A whole segment in one numpy call: OMPL's default validator calls the state checker
    once per state, and the per-call overhead halved InformedRRT*'s speed."""

    def __init__(self, si: ob.SpaceInformation, world: CollisionWorld) -> None:
        super().__init__(si)
        self._world = world

    def checkMotion(self, a: ob.State, b: ob.State) -> bool:
        return self._world.motion_valid((a[0], a[1], a[2]), (b[0], b[1], b[2]))


@dataclass(frozen=True)
class _Run:
    """One OMPL solve: the exact path (None without one) and whether time ran out."""

    points: list[NED] | None
    timed_out: bool


def _ned(p: Sequence[float]) -> NED:
    return (float(p[0]), float(p[1]), float(p[2]))


class OmplPlanner:
    """The Planner protocol on OMPL (see the module docstring)."""

    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings
        if self.settings.planner not in OMPL_PLANNERS:
            raise ValueError(f"not an OMPL planner: {self.settings.planner!r}; "
                             f"known: {', '.join(OMPL_PLANNERS)}")
        self.name = self.settings.planner
        ompl_log.route_ompl_log()

    # -- the protocol ---------------------------------------------------------------------

    def plan(self, start: NED, goal: NED, world: CollisionWorld | None,
             budget_s: float) -> Path | PlanningFailure:
        if world is None:  # nothing known is not the same as free: never fly blind
            return PlanningFailure(FailureKind.NO_PATH_FOUND, "no map to plan in")
        t0 = world.meter.now()
        deadline = t0 + budget_s
        ends = self._ends(_ned(start), _ned(goal), world)
        if isinstance(ends, PlanningFailure):
            return ends
        prefix, s, g = ends
        if math.dist(s, g) < _SAME_POINT_M:  # already there (perhaps after a repair hop)
            return Path(tuple(prefix if len(prefix) > 1 else prefix + [g]), source="straight")
        yaw_free = False
        if self.settings.staged:
            result = self._disc_first(s, g, world)
            yaw_free, padded_s = result is not None, 0.0
            if result is None or _length(result[0]) > _DETOUR * math.dist(s, g):
                facing, padded_s = self._feasible(s, g, world, t0, deadline)
                if facing is not None and (result is None or _cost(facing[0], world)
                                           < _cost(result[0], world) / _DETOUR):
                    result, yaw_free = facing, False
            if result is None:
                # Without the spare voxel the plan gets its whole budget still: a hard scene
                # (a tight gap) needs the fallback planner, which comes last.
                result = self._fallback(s, g, world, deadline + padded_s)
        else:
            result = self._thesis(s, g, world, budget_s)
        if isinstance(result, PlanningFailure):
            return result
        points, source = result
        return Path(tuple(prefix + points[1:]), source=source,
                    compute_ms=(world.meter.now() - t0) * 1e3, yaw_free=yaw_free)

    def refine(self, path: Path, world: CollisionWorld | None, budget_s: float,
               stop: Callable[[], bool] | None = None) -> Path | None:
        if world is None or len(path.points) < 2 or budget_s <= 0:
            return None
        t0 = world.meter.now()
        pts = list(path.points)
        first = next((i for i, p in enumerate(pts) if world.valid_point(*p)), None)
        if first is None or first == len(pts) - 1:
            return None
        prefix, s, g = pts[:first], pts[first], pts[-1]  # keep a repair hop as it is
        if math.dist(s, g) < _NOTHING_TO_REFINE_M:
            return None  # OMPL's informed sampler raises on ends this close (its PHS)
        staged = self.settings.staged  # thesis mode: the planner's raw path, no smoothing
        if staged:
            padded = world.padded()
            if padded.valid_point(*s) and padded.valid_point(*g):
                world = padded
        candidates = []
        if staged and world.path_valid(pts[first:]):
            candidates.append(smooth(pts[first:], world.motion_valid))
        if self.name != "rrt_connect":
            run = self._solve(self.name, world, s, g, budget_s, satisfice=False, stop=stop)
            if run.points is not None:
                candidates.append(self._polish(run.points, world) if staged else run.points)
        valid = [c for c in candidates if world.path_valid(c)
                 and math.dist(c[0], s) < _SAME_POINT_M and math.dist(c[-1], g) < _SAME_POINT_M]
        if not valid:
            return None
        chosen = min(valid, key=lambda c: _cost(c, world))
        if _cost(chosen, world) >= (1.0 - _REFINE_GAIN) * _cost(pts[first:], world):
            return None
        return Path(tuple(prefix + chosen), source=self.name,
                    compute_ms=(world.meter.now() - t0) * 1e3, yaw_free=path.yaw_free)

    def close(self) -> None:
        """Flush OMPL's log and collect what per-call OMPL objects may have left."""
        ompl_log.drain()
        gc.collect()

    # -- stages ---------------------------------------------------------------------------

    def _ends(self, start: NED, goal: NED,
              world: CollisionWorld) -> tuple[list[NED], NED, NED] | PlanningFailure:
        """The ends OMPL plans between: the goal cut to the state box, and start and goal
        moved out of obstacles (the thesis's fixInvalidInputStates)."""
        radius = self.settings.repair_radius_m
        if not world.bounds.contains(goal)[0]:
            goal = intermediate_goal(start, goal, world.bounds,
                                     self.settings.half_extents_yawfree)
        prefix = [start]
        if not world.valid_point(*start):
            fixed = world.repair(start, radius)
            if fixed is None:
                return PlanningFailure(FailureKind.START_OCCUPIED,
                                       f"no valid state within {radius:.1f} m of the start")
            prefix.append(fixed)
            start = fixed
        # The goal must hold the vehicle at any heading: it arrives however its path ends.
        if not world.valid_everywhere(goal):
            fixed = world.repair(goal, radius, every_heading=True)
            if fixed is None:
                return PlanningFailure(FailureKind.GOAL_OCCUPIED,
                                       f"no valid state within {radius:.1f} m of the goal")
            goal = fixed
        return prefix, start, goal

    def _disc_first(self, s: NED, g: NED, world: CollisionWorld
                    ) -> tuple[list[NED], str] | None:
        """With the box facing its way (`oriented`), first the bounded stages for the disc
        it sweeps at any yaw (with the spare voxel, then without): that path keeps the
        box's diagonal clear whatever the yaw does (a gust, a yaw that lags the turn), so
        the box facing its way, with only its margin beside the airframe, flies only where
        the disc finds no way or a much longer one (a window, a narrow corridor)."""
        disc = world.yaw_free()
        if disc is world or not (disc.valid_point(*s) and disc.valid_everywhere(g)):
            return None
        padded = disc.padded()
        if padded.valid_point(*s) and padded.valid_everywhere(g):
            found = self._quick(s, g, padded, cells=False)
            if found is not None:
                return found
        return self._quick(s, g, disc)

    def _feasible(self, s: NED, g: NED, world: CollisionWorld, t0: float, deadline: float
                  ) -> tuple[tuple[list[NED], str] | None, float]:
        """The first safe path, and the compute time spent with the spare voxel. The bounded
        stages (straight line, grid search) run with the voxel and without before any
        sampling: a corridor's bend that only the true box passes on the grid then costs
        one more grid search, not RRTConnect's tries first. A path with the spare voxel is
        kept unless the true box's is clearly shorter (see `_DETOUR`)."""
        clock = world.meter.now
        feasible_end = min(deadline, t0 + self.settings.feasible_budget_s)
        padded = world.padded()
        out = self._roomy_start(s, g, world)
        padded_s = 0.0
        result = None

        def wanting(found: tuple[list[NED], str] | None) -> bool:
            """No path yet, or one the true box may clearly beat (see `_DETOUR`)."""
            return found is None or _length(found[0]) > _DETOUR * math.dist(s, g)

        if out is not None:
            began = clock()
            result = _prefixed(out, self._quick(out[-1], g, padded, cells=False))
            padded_s += clock() - began
        if wanting(result):
            result = _shorter(result, self._quick(s, g, world), world)
        if result is not None:
            return result, padded_s
        if out is not None:
            began = clock()
            result = _prefixed(out, self._sampled(out[-1], g, padded, (t0 + feasible_end) / 2))
            padded_s += clock() - began
        if wanting(result):
            result = _shorter(result, self._sampled(s, g, world, feasible_end), world)
        return result, padded_s

    def _roomy_start(self, s: NED, g: NED, world: CollisionWorld) -> list[NED] | None:
        """Where planning with a voxel to spare starts (see the module docstring): the start,
        or a step out of the grown obstacles when it is just inside them; None when the
        goal is inside them or the start cannot step out."""
        padded = world.padded()
        if not padded.valid_point(*g):
            return None
        if padded.valid_point(*s):
            return [s]
        fixed = padded.repair(s, _STEP_OUT_M)
        if fixed is None or not world.motion_valid(s, fixed):
            return None
        return [s, fixed]

    def _quick(self, s: NED, g: NED, world: CollisionWorld, cells: bool = True
               ) -> tuple[list[NED], str] | None:
        """The straight line, else the grid search's path (see grid_search): its path is
        near the shortest (a bounded wave, no luck involved) and it passes narrow bands.
        `cells`: search single cells where blocks find nothing (with the spare voxel that
        is not needed: a gap it passes on cells, the true box passes on blocks)."""
        if world.motion_valid(s, g):
            return [s, g], "straight"
        guided = self._grid(s, g, world, cells)
        return (guided, "grid") if guided is not None else None

    def _sampled(self, s: NED, g: NED, world: CollisionWorld,
                 deadline: float) -> tuple[list[NED], str] | None:
        """RRTConnect where the grid finds nothing (a gap narrower than its blocks). Its
        first path is random in shape, its side of an obstacle a coin toss, so several
        tries within the budget, polished, and the shortest kept, pick the better side far
        more often than one."""
        clock = world.meter.now
        began = clock()
        stage_end = min(deadline, began + self.settings.feasible_budget_s)
        found: list[list[NED]] = []
        while len(found) < _FEASIBLE_TRIES:
            left = stage_end - clock()
            if found:  # more tries only while they are cheap: latency comes first
                left = min(left, began + _EXTRA_TRIES_S - clock())
            if left <= 0 or (found and left < _MIN_TRY_S):
                break
            run = self._solve("rrt_connect", world, s, g, left, satisfice=True,
                              range_m=min(self.settings.range_m, _FEASIBLE_RANGE_M))
            if run.points is None:
                break
            found.append(self._polish(run.points, world))
        return (min(found, key=lambda f: _cost(f, world)), "rrt_connect") if found else None

    def _fallback(self, s: NED, g: NED, world: CollisionWorld,
                  deadline: float) -> tuple[list[NED], str] | PlanningFailure:
        """The configured planner on the true box with what is left, after a check that the
        goal can be reached at all (so a cut-off goal fails at once, not at the deadline)."""
        if not world.reachable(s, g):
            return PlanningFailure(FailureKind.NO_PATH_FOUND, "the goal is cut off from the start")
        run = self._solve(self.name, world, s, g, deadline - world.meter.now(),
                          satisfice=True)
        if run.points is not None:
            return self._polish(run.points, world), self.name
        return PlanningFailure(FailureKind.PLANNER_TIMED_OUT, "no path within the budget")

    def _thesis(self, s: NED, g: NED, world: CollisionWorld,
                budget_s: float) -> tuple[list[NED], str] | PlanningFailure:
        run = self._solve(self.name, world, s, g, budget_s, satisfice=False)
        if run.points is not None:
            return run.points, self.name
        if run.timed_out and world.reachable(s, g):
            return PlanningFailure(FailureKind.PLANNER_TIMED_OUT, "no path within the budget")
        return PlanningFailure(FailureKind.NO_PATH_FOUND, f"{self.name} found no path")

    def _grid(self, s: NED, g: NED, world: CollisionWorld, cells: bool = True
              ) -> list[NED] | None:
        """The grid search's path (see grid_search), polished, if it checks out. Where its
        blocks find none, the cells themselves, within a bound on the search: a start in a
        pocket of seen-free space (a wall ahead, unseen space beside) often leaves it only
        through a gap one cell wide, which sampling finds late or not at all."""
        raw = grid_path(world, s, g)
        if raw is None and cells:
            raw = grid_path(world, s, g, block_cells=1, max_steps=_FINE_STEPS)
        if raw is None:
            return None
        points = self._polish(raw, world)
        return points if world.path_valid(points) else None

    def _polish(self, points: list[NED], world: CollisionWorld) -> list[NED]:
        """Shortcut and corner-cut a planner's path, its turns given room where the yaw
        sweeps into something (turn_room); the raw one if that went wrong."""
        smoothed = smooth(points, world.motion_valid)
        if world.path_valid(smoothed):
            return smoothed
        for candidate in (smoothed, points):
            roomy = give_turns_room(candidate, world)
            if roomy is not None:
                return roomy
        return points

    # -- OMPL -----------------------------------------------------------------------------

    def _planner(self, name: str, si: ob.SpaceInformation, range_m: float) -> ob.Planner:
        s = self.settings
        if name == "rrt_connect":
            p = og.RRTConnect(si)
            p.setRange(range_m)
        elif name == "informed_rrt_star":
            p = og.InformedRRTstar(si)
            p.setRange(range_m)
            p.setRewireFactor(s.rewire_factor)
        elif name == "bit_star":
            p = og.BITstar(si)
            p.setRewireFactor(s.rewire_factor)
        elif name == "aorrtc":
            p = og.AORRTC(si)
            p.setRange(range_m)
        else:
            raise ValueError(f"not an OMPL planner: {name!r}")
        return p

    def _solve(self, name: str, world: CollisionWorld, start: NED, goal: NED,
               budget_s: float, satisfice: bool, range_m: float | None = None,
               stop: Callable[[], bool] | None = None) -> _Run:
        """One SimpleSetup, built, solved and dropped. `satisfice` stops optimising
        planners at their first exact path."""
        if budget_s <= 0:
            return _Run(None, timed_out=True)
        seed = world.meter.seed()
        if seed is not None:  # every OMPL generator made from here on draws its seed from it
            ou.RNG.setSeed(seed)
        space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        for i in range(3):
            bounds.setLow(i, float(world.bounds.lo[i]))
            bounds.setHigh(i, float(world.bounds.hi[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(lambda st: world.valid_point(st[0], st[1], st[2]))
        si = ss.getSpaceInformation()
        si.setMotionValidator(_SegmentCheck(si, world))
        extent = space.getMaximumExtent()
        if extent > 0:
            si.setStateValidityCheckingResolution(min(1.0, world.check_step_m / extent))
        # si's states belong to Python (freed with their wrapper; si.freeState would free
        # them twice); the space's allocState leaks one state per call.
        a, b = si.allocState(), si.allocState()
        for i in range(3):
            a[i], b[i] = start[i], goal[i]
        ss.setStartAndGoalStates(a, b)
        objective = ob.PathLengthOptimizationObjective(si)
        if satisfice:
            objective.setCostThreshold(ob.Cost(math.inf))
        ss.setOptimizationObjective(objective)
        # AORRTC must be set up before it is deleted (it segfaults otherwise): setup() right
        # after setPlanner, before anything can raise.
        ss.setPlanner(self._planner(name, si, range_m or self.settings.range_m))
        try:
            ss.setup()
            status = ss.solve(_until(world.meter, budget_s, stop)).getStatus()
            points = None
            if ss.haveExactSolutionPath():
                points = self._exact_points(ss, si, world, start, goal, simplify=satisfice)
            timed_out = status in (ob.PlannerStatus.TIMEOUT,
                                   ob.PlannerStatus.APPROXIMATE_SOLUTION)
            return _Run(points, timed_out)
        finally:
            ompl_log.drain()

    @staticmethod
    def _exact_points(ss: og.SimpleSetup, si: ob.SpaceInformation, world: CollisionWorld,
                      start: NED, goal: NED, simplify: bool) -> list[NED] | None:
        path = ss.getSolutionPath()
        points = _states(path)
        if simplify:
            # OMPL's simplifier can return a path that "may slightly touch on an invalid
            # region" (it says so in a warning): keep it only if it checks out.
            simpler = og.PathSimplifier(si)
            simpler.simplify(path, _until(world.meter, _SIMPLIFY_S))
            simplified = _states(path)
            if world.path_valid(simplified):
                points = simplified
        # AORRTC may report an exact zero-length path (start = goal as it sees it).
        if (len(points) < 2 or _length(points) < _SAME_POINT_M
                or math.dist(points[0], start) > _SAME_POINT_M
                or math.dist(points[-1], goal) > _SAME_POINT_M):
            return None
        return points


def _until(meter: WallMeter, budget_s: float, stop: Callable[[], bool] | None = None
           ) -> float | ob.PlannerTerminationCondition:
    """`budget_s` for OMPL: wall seconds as they are (OMPL's own timer), or a condition on
    the meter's time, which also ends when `stop()` is true."""
    if not meter.deterministic and stop is None:
        return budget_s
    end = meter.now() + budget_s

    def done() -> bool:
        meter.polls += 1  # priced too, so a planner that checks nothing still runs out
        return meter.now() >= end or (stop is not None and stop())

    return ob.PlannerTerminationCondition(done)


def _prefixed(prefix: list[NED], found: tuple[list[NED], str] | None
              ) -> tuple[list[NED], str] | None:
    """A path found from the last point of `prefix`, with the prefix in front."""
    if found is None:
        return None
    return prefix + found[0][1:], found[1]


def _shorter(kept: tuple[list[NED], str] | None, other: tuple[list[NED], str] | None,
             world: CollisionWorld) -> tuple[list[NED], str] | None:
    """`other` where there is no `kept`, or where it is clearly cheaper (see `_DETOUR`)."""
    if other is None:
        return kept
    if kept is None or _cost(other[0], world) < _cost(kept[0], world) / _DETOUR:
        return other
    return kept


def _cost(points: Sequence[NED], world: CollisionWorld) -> float:
    """What paths are compared by: length, the unseen priced (CollisionWorld.priced_m)."""
    return world.priced_m(points, UNSEEN_COST)


def _states(path: og.PathGeometric) -> list[NED]:
    return [(float(st[0]), float(st[1]), float(st[2])) for st in path.getStates()]


def _length(points: Sequence[NED]) -> float:
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))
