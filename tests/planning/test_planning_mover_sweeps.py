"""Yielding to movers: a path is flown only up to short of where it enters a mover's sweep,
the way out of a sweep is never blocked, and a vehicle in a mover's way steps out of it
across the mover's motion, never into what the map shows occupied."""

from __future__ import annotations

import math

import numpy as np
import shipped_settings
from planning_scenes import add_box, free_tree, world_of

from avoidd.mapping.movers import MoverTracker, SweptBox
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.mover_sweeps import Sweeps
from avoidd.planning.replanner import FreeUpdate, PathUpdate, Replanner, ReplanSettings

RADIUS, HALF_H = 0.42, 0.15


def _walker(at_ne, velocity_ne, horizon_s: float = 2.0, half_m: float = 0.25) -> SweptBox:
    """A person's box at `at_ne` swept along `velocity_ne` over `horizon_s` (no growth)."""
    t = np.linspace(0.0, horizon_s, 21)[:, None]
    c = np.asarray(at_ne, float) + np.asarray(velocity_ne, float) * t
    return SweptBox(1, c - half_m, c + half_m, (-1.8, 0.0), np.asarray(velocity_ne, float))


def test_a_path_across_a_walkers_way_enters_its_sweep_where_its_near_side_is():
    sweeps = Sweeps([_walker((6.0, -3.0), (0.0, 1.5))], RADIUS, HALF_H)
    path = [(0.0, 0.0, -1.5), (12.0, 0.0, -1.5)]
    entry = sweeps.first_entry_m(path)
    assert entry is not None
    assert abs(entry - (6.0 - 0.25 - RADIUS)) <= 0.11
    assert sweeps.first_entry_m(path, max_m=entry - 0.2) is None  # beyond the look-ahead
    # Over its head: the sweep spans its height and the vehicle's, no more.
    assert sweeps.first_entry_m([(0.0, 0.0, -2.5), (12.0, 0.0, -2.5)]) is None
    # Behind it (where it has been) is free: the way to pass.
    assert sweeps.first_entry_m([(0.0, -4.5, -1.5), (12.0, -4.5, -1.5)]) is None


def test_the_way_out_of_a_sweep_is_not_an_entry_but_coming_back_is():
    sweeps = Sweeps([_walker((6.0, -3.0), (0.0, 1.5))], RADIUS, HALF_H)
    out = [(6.0, -1.0, -1.5), (2.0, -1.0, -1.5)]
    assert sweeps.inside(np.array(out[0]))[0]
    assert sweeps.first_entry_m(out) is None
    assert sweeps.leaves_within(out, 1.0)
    assert not sweeps.leaves_within([(6.0, -1.0, -1.5), (6.0, 0.0, -1.5)], 1.0)
    back = out + [(2.0, -1.0, -1.5), (9.0, -1.0, -1.5)]
    assert sweeps.first_entry_m(back) is not None


def test_in_a_walkers_way_the_vehicle_steps_across_its_motion_and_not_into_a_wall():
    here = (6.0, 0.0, -1.5)
    tree = free_tree(center=here)
    world = world_of(tree, here, (12.0, 0.0, -1.5))
    sweeps = Sweeps([_walker((6.0, -3.0), (0.0, 1.5))], RADIUS, HALF_H)
    out = sweeps.escape(here, world)
    assert out is not None
    assert not sweeps.inside(np.array(out))[0]
    step = np.subtract(out, here)
    assert abs(step[0]) > 3 * abs(step[1]) and 0.6 < abs(step[0]) < 1.2  # across, short
    # A wall just north: the step goes south.
    add_box(tree, (6.9, -3.0, -3.0), (7.1, 3.0, 0.0))
    walled = world_of(tree, here, (12.0, 0.0, -1.5))
    out = sweeps.escape(here, walled)
    assert out is not None and out[0] < here[0] - 0.5
    # Walled in on both sides: no step, rather than one through a wall.
    add_box(tree, (4.9, -3.0, -3.0), (5.1, 3.0, 0.0))
    assert sweeps.escape(here, world_of(tree, here, (12.0, 0.0, -1.5))) is None


class _World:
    """Everything free and seen; the planner is never asked in these tests."""

    map_t_s = 1.0
    check_step_m = 0.05

    def for_path(self, path):
        return self

    def first_blocked_m(self, points, max_m=math.inf, leave_m=0.0):
        return None

    def seen_free_m(self, points):
        p = np.asarray(points, float)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    def valid(self, points, headings=None):
        return np.ones(len(np.asarray(points).reshape(-1, 3)), bool)

    def occupied(self, points, headings=None):
        return ~self.valid(points)


class _Straight:
    name = "informed_rrt_star"

    def plan(self, start, goal, world, budget_s):
        from avoidd.planning.base import Path
        return Path((tuple(start), tuple(goal)), source="straight")


# A new map's export; the world built from it is the test's own (`r._build`).
_MAP = MapExport(b"", 0.1, 0.1, 0, ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))


def _replanner(sweeps: Sweeps) -> Replanner:
    r = Replanner(ReplanSettings(shipped_settings.planner()), _Straight(), needs_map=False)
    r.world = _World()
    r.request(1, (0.0, 0.0, -1.5), (12.0, 0.0, -1.5))
    r.step(0.0)
    r.sweeps = sweeps
    return r


def test_the_replanner_yields_short_of_a_sweep_without_replanning():
    r = _replanner(Sweeps([_walker((6.0, -3.0), (0.0, 1.5))], RADIUS, HALF_H))
    r.progress((1.0, 0.0, -1.5), (1.0, 0.0, -1.5), (2.0, 0.0, 0.0))
    r._export = _MAP  # a new map: a re-check is due
    r._build = lambda *a: r.world
    updates = r.step(0.1)
    assert len(updates) == 1 and isinstance(updates[0], FreeUpdate)
    u = updates[0]
    assert u.yielding and not u.blocked
    assert u.seen_free_m < 6.0 - 0.25 - RADIUS and u.seen_free_m > 4.0


def test_the_replanner_steps_out_of_the_way_of_a_walker_coming_at_it():
    r = _replanner(Sweeps([_walker((9.0, 0.0), (-1.5, 0.0))], RADIUS, HALF_H))
    r.progress((6.0, 0.0, -1.5), (6.0, 0.0, -1.5), (0.0, 0.0, 0.0))
    r._export = _MAP
    r._build = lambda *a: r.world
    updates = r.step(0.1)
    assert len(updates) == 1 and isinstance(updates[0], PathUpdate)
    u = updates[0]
    assert u.reason == "escape" and not u.final
    end = u.path.points[-1]
    assert abs(end[1]) > 0.25 + RADIUS and end[0] < 6.2  # aside, not toward it


def _candidate_cap(at_ne, top_m: float) -> float:
    """The speed cap of the re-check after a map with one new blob standing at `at_ne`
    (0.5 m square, from the floor up to `top_m`)."""
    r = _replanner(Sweeps([], RADIUS, HALF_H))
    r.movers = MoverTracker(0.1)
    lo = np.floor(np.array([at_ne[0] - 0.25, at_ne[1] - 0.25, -top_m]) / 0.1).astype(int)
    hi = np.ceil(np.array([at_ne[0] + 0.25, at_ne[1] + 0.25, 0.0]) / 0.1).astype(int) - 1
    axes = [np.arange(a, b + 1) for a, b in zip(lo, hi)]
    blob = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    r.movers.update(blob, np.ones(len(blob), int), 0.1)
    r.candidates = r._candidate_sweeps(0.1, RADIUS)
    r.progress((1.0, 0.0, -1.5), (1.0, 0.0, -1.5), (2.0, 0.0, 0.0))
    r._export = _MAP
    r._build = lambda *a: r.world
    (u,) = r.step(0.1)
    assert isinstance(u, FreeUpdate) and not u.yielding
    return u.speed_cap_m_s


def test_a_new_blob_as_low_as_a_person_near_the_way_caps_the_speed_until_it_is_known():
    """Two metres beside the path a new person-sized blob could be someone about to cross:
    the vehicle slows as for a mover. Far aside, or as tall as a pole, it does not."""
    capped = ReplanSettings(shipped_settings.planner()).mover_speed_m_s
    assert _candidate_cap((6.0, -2.0), 1.8) == capped
    assert _candidate_cap((6.0, -9.0), 1.8) == math.inf
    assert _candidate_cap((6.0, -2.0), 3.5) == math.inf
