"""The Replanner's decisions, with a fake world and a fake planner: when it plans, re-checks,
replans from where, and what it reports."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shipped_settings

from avoidd.mapping.snapshot import MapExport
from avoidd.planning.base import FailureKind, Path, PlanningFailure
from avoidd.planning.compute import CALL_S, ModelMeter
from avoidd.planning.replanner import (
    FreeUpdate,
    PathUpdate,
    PlanFailed,
    Replanner,
    ReplanSettings,
)


class FakeWorld:
    """A world where `blocked_at` (a point) blocks anything within 0.5 m of it."""

    def __init__(self, map_t_s: float, blocked_at=None, seen_free_m: float = 4.0) -> None:
        self.map_t_s = map_t_s
        self.blocked_at = None if blocked_at is None else np.asarray(blocked_at, float)
        self.free = seen_free_m

    def for_path(self, path) -> FakeWorld:
        """One footprint only: every path is re-checked here."""
        return self

    def _samples(self, points):
        pts = np.asarray(points, float)
        out = [(0.0, pts[0])]
        s = 0.0
        for a, b in zip(pts, pts[1:]):
            n = max(1, int(np.linalg.norm(b - a) / 0.05))
            for k in range(1, n + 1):
                out.append((s + np.linalg.norm(b - a) * k / n, a + (b - a) * k / n))
            s += np.linalg.norm(b - a)
        return out

    def first_blocked_m(self, points, max_m=math.inf, leave_m=0.0):
        if self.blocked_at is None:
            return None
        for s, p in self._samples(points):
            if s > max_m:
                return None
            if np.linalg.norm(p - self.blocked_at) < 0.5:
                return s
        return None

    def seen_free_m(self, points):
        return min(self.free, Path(tuple(map(tuple, points))).length_m)


class FakePlanner:
    name = "informed_rrt_star"

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.fail = False
        self.reach: float | None = None  # cut paths this far from the start (a partial goal)

    def plan(self, start, goal, world, budget_s):
        self.calls.append((start, goal))
        if self.fail:
            return PlanningFailure(FailureKind.NO_PATH_FOUND, "walled in")
        end = goal
        if self.reach is not None and math.dist(start, goal) > self.reach:
            d = np.subtract(goal, start) / math.dist(start, goal)
            end = tuple(np.add(start, d * self.reach))
        mid = tuple((np.add(start, end) / 2) + np.array([0.0, 1.0, 0.0]))
        return Path((tuple(start), mid, tuple(end)), source="rrt_connect")

    def refine(self, path, world, budget_s, stop=None):
        return Path((path.points[0], path.points[-1]), source="informed_rrt_star")


def _export(t_s: float) -> MapExport:
    return MapExport(b"", 0.1, t_s, 0, ((0, 0, 0), (1, 1, 1)))


def _replanner(world_for, needs_map=True):
    planner = FakePlanner()
    settings = ReplanSettings(shipped_settings.planner(), lookahead_m=8.0, stray_m=1.0)
    built = []

    def build(export, bounds, near_center, near_radius_m):
        built.append((bounds, tuple(near_center), near_radius_m))
        return world_for(export.t_s)

    return Replanner(settings, planner, needs_map, build), planner, built


START, GOAL = (0.0, 0.0, -2.0), (10.0, 0.0, -2.0)


def test_no_path_before_the_first_map_then_a_new_path_from_the_start() -> None:
    r, planner, built = _replanner(lambda t: FakeWorld(t))
    r.request(1, START, GOAL)
    assert r.step(0.0) == []
    r.on_map(_export(0.1))
    (update,) = r.step(0.1)
    assert isinstance(update, PathUpdate)
    assert update.reason == "new" and update.leg_id == 1 and update.final
    assert update.path.points[0] == START and update.map_t_s == 0.1
    assert update.seen_free_m == 4.0
    bounds, near_center, near_radius = built[0]
    # Hovering: the stopping distance at 0.5 m/s (the least it assumes) plus 0.5 m.
    assert near_center == START and math.isclose(near_radius, 0.5625)
    r.progress(START, START, (3.0, 0.0, 0.0))
    r.on_map(_export(0.2))
    r.step(0.2)
    assert math.isclose(built[-1][2], 2.75)  # at 3 m/s: 2.25 m to stop, plus 0.5 m


def test_without_a_map_planner_the_path_comes_at_once() -> None:
    r, _, _ = _replanner(lambda t: FakeWorld(t), needs_map=False)
    r.request(1, START, GOAL)
    (update,) = r.step(0.0)
    assert isinstance(update, PathUpdate) and update.seen_free_m == math.inf


def test_a_clear_path_is_rechecked_on_every_map_and_reports_the_free_length() -> None:
    r, planner, _ = _replanner(lambda t: FakeWorld(t, seen_free_m=3.0))
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    first = r.step(0.1)[0]
    r.step(0.15)  # the refinement
    path = r._leg.path.points
    r.progress(path[0], path[0], (0.0, 0.0, 0.0))
    r.on_map(_export(0.2))
    (free,) = r.step(0.2)
    assert isinstance(free, FreeUpdate) and not free.blocked
    assert free.path_id != first.path_id  # the refined path is the current one
    assert free.seen_free_m == 3.0
    assert len(planner.calls) == 1


def test_refinement_follows_a_fast_path() -> None:
    r, _, _ = _replanner(lambda t: FakeWorld(t))
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    fast = r.step(0.1)[0]
    (refined,) = r.step(0.15)
    assert refined.reason == "refined" and refined.path.source == "informed_rrt_star"
    assert refined.path.length_m < fast.path.length_m
    assert r.step(0.2) == []


def test_an_obstacle_on_the_path_brakes_and_replans_from_the_reference() -> None:
    worlds = {0.1: FakeWorld(0.1)}
    r, planner, _ = _replanner(lambda t: worlds.get(t) or FakeWorld(t, blocked_at=(6, 0, -2)))
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    r.step(0.1)
    r.step(0.12)  # refined to the straight line, which the obstacle will block
    reference = (2.0, 0.0, -2.0)
    r.progress(reference, (1.8, 0.0, -2.0), (3.0, 0.0, 0.0))
    r.on_map(_export(0.5))
    (brake,) = r.step(0.5)
    (new,) = r.step(0.52)
    assert isinstance(brake, FreeUpdate) and brake.blocked
    assert 5.0 < brake.seen_free_m < 5.6  # 2 m along, blocked 3.5 m later, less 0.3 m
    assert isinstance(new, PathUpdate) and new.reason == "blocked" and new.map_t_s == 0.5
    # The new path keeps 0.4 s of the old one at 3 m/s (the vehicle is moving on while it is
    # planned), and is planned from there.
    assert new.path.points[0] == reference
    assert np.allclose(planner.calls[-1][0], (3.2, 0.0, -2.0))


def test_a_replan_close_to_the_obstacle_commits_no_further_than_short_of_it() -> None:
    worlds = {0.1: FakeWorld(0.1)}
    r, planner, _ = _replanner(lambda t: worlds.get(t) or FakeWorld(t, blocked_at=(3.5, 0, -2)))
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    r.step(0.1)
    r.step(0.12)
    r.progress((2.0, 0.0, -2.0), (1.8, 0.0, -2.0), (3.0, 0.0, 0.0))
    r.on_map(_export(0.5))
    r.step(0.5)
    r.step(0.52)
    start = planner.calls[-1][0]
    assert start[0] <= 3.0 - 0.6 + 0.05 + 1e-6  # blocked from 3.0 m (sampled every 0.05 m)


def test_a_vehicle_off_its_reference_replans_from_where_it_is() -> None:
    r, planner, _ = _replanner(lambda t: FakeWorld(t))
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    r.step(0.1)
    r.step(0.12)
    vehicle = (2.0, 1.6, -2.0)
    r.progress((2.0, 0.0, -2.0), vehicle, (0.0, 0.0, 0.0))
    r.on_map(_export(0.3))
    (update,) = r.step(0.3)
    assert update.reason == "strayed" and planner.calls[-1][0] == vehicle


def test_a_failed_plan_is_reported_and_retried_on_the_next_map() -> None:
    r, planner, _ = _replanner(lambda t: FakeWorld(t))
    planner.fail = True
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    (failed,) = r.step(0.1)
    assert isinstance(failed, PlanFailed) and failed.failure.kind == FailureKind.NO_PATH_FOUND
    assert r.step(0.15) == []  # no new map: nothing new to try
    planner.fail = False
    r.on_map(_export(0.2))
    (update,) = r.step(0.2)
    assert isinstance(update, PathUpdate)


def test_a_partial_path_is_extended_toward_the_goal() -> None:
    r, planner, _ = _replanner(lambda t: FakeWorld(t))
    planner.reach = 6.0
    r.request(1, START, (30.0, 0.0, -2.0))
    r.on_map(_export(0.1))
    (first,) = r.step(0.1)
    assert not first.final and math.isclose(first.path.goal[0], 6.0)
    r.step(0.12)  # refined
    r.progress((4.0, 0.0, -2.0), (4.0, 0.0, -2.0), (3.0, 0.0, 0.0))
    assert all(not isinstance(u, PathUpdate) for u in r.step(0.5))
    (extended,) = r.step(1.2)
    assert extended.reason == "extended" and extended.path.goal[0] > first.path.goal[0]


def test_a_map_that_came_without_a_leg_is_planned_on_when_one_is_asked_for() -> None:
    """After a hold the next leg plans on the newest map, not waits for another or plans
    on the one from before the hold."""
    r, planner, built = _replanner(lambda t: FakeWorld(t))
    r.on_map(_export(0.1))
    r.on_map(_export(0.3))
    assert r.step(0.3) == [] and not r.has_work
    r.request(1, START, GOAL)
    (update,) = r.step(0.35)
    assert isinstance(update, PathUpdate) and update.map_t_s == 0.3


def test_cancel_stops_planning() -> None:
    r, planner, _ = _replanner(lambda t: FakeWorld(t))
    r.request(1, START, GOAL)
    r.cancel()
    r.on_map(_export(0.1))
    assert r.step(0.1) == [] and planner.calls == []


def test_a_refinement_cut_short_by_a_map_resumes_within_its_budget() -> None:
    # Each refinement here is cut short by a waiting map after 0.1 s of (modelled) compute;
    # it is tried again after the map, until three quarters of its 0.25 s budget are spent.
    meter = ModelMeter()
    planner = FakePlanner()
    r = Replanner(ReplanSettings(shipped_settings.planner(refine_budget_s=0.25)), planner,
                  build_world=lambda export, *_: FakeWorld(export.t_s), meter=meter)
    budgets = []

    def refine(path, world, budget_s, stop=None):
        budgets.append(budget_s)
        meter.calls += round(0.1 / CALL_S)
        assert stop is not None and stop()
        return None

    planner.refine = refine
    r.interrupt = lambda: True
    r.request(1, START, GOAL)
    r.on_map(_export(0.1))
    (update,) = r.step(0.1)
    assert update.path.source == "rrt_connect" and r.has_work
    assert r.step(0.2) == [] and r.has_work
    assert r.step(0.3) == [] and not r.has_work
    assert [round(b, 3) for b in budgets] == [0.25, 0.15]


def test_updates_say_how_old_the_map_is_and_how_often_maps_come() -> None:
    """For the speed cap on slow maps: the newest frame in the map planned on (its export
    time when it names none) and the time between the maps planned on lately."""
    r, _, _ = _replanner(lambda t: FakeWorld(t))
    r.request(1, START, GOAL)
    r.on_map(replace(_export(1.0), seen_t_s=0.7))
    (first,) = r.step(1.0)
    assert isinstance(first, PathUpdate)
    assert (first.seen_t_s, first.map_period_s) == (0.7, None)  # one map: no period yet
    r.step(1.05)  # the refinement
    path = r._leg.path.points
    r.progress(path[0], path[0], (0.0, 0.0, 0.0))
    for t_s, seen in ((1.5, 1.2), (1.6, None)):
        r.on_map(replace(_export(t_s), seen_t_s=seen))
        (update,) = r.step(t_s)
    assert isinstance(update, FreeUpdate)
    assert update.seen_t_s == 1.6 and update.map_period_s == pytest.approx(0.5)
