"""Planner settings and the registry of planners by name."""

from __future__ import annotations

import math

import pytest

from avoidd.planning.registry import make_planner
from avoidd.planning.settings import OMPL_PLANNERS, PLANNER_NAMES, PlannerSettings
from avoidd.planning.straight_line import StraightLinePlanner


def test_defaults_follow_the_thesis():
    s = PlannerSettings()
    assert s.planner == "informed_rrt_star" and s.staged
    assert s.box_size_m == (0.8, 0.8, 0.5) and s.state_box_m == (20.0, 20.0, 4.0)
    assert (s.range_m, s.rewire_factor, s.repair_radius_m) == (4.0, 1.5, 1.5)
    assert (s.feasible_budget_s, s.refine_budget_s, s.check_step_m) == (0.08, 0.1, 0.05)
    assert s.min_down_m is None and s.max_down_m is None and s.fence_radius_m is None


def test_the_yaw_free_box_holds_the_drone_at_every_heading():
    hx, hy, hz = PlannerSettings().half_extents_yawfree
    assert hx == hy == pytest.approx(math.hypot(0.8, 0.8) / 2)
    assert hz == 0.25


@pytest.mark.parametrize("bad", [dict(planner="astar"), dict(range_m=0.0),
                                 dict(box_size_m=(0.8, -1.0, 0.5)), dict(check_step_m=0.0),
                                 dict(min_down_m=-1.0, max_down_m=-2.0),
                                 dict(fence_radius_m=0.0)])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ValueError):
        PlannerSettings(**bad)


def test_every_name_makes_its_planner():
    assert set(PLANNER_NAMES) == {*OMPL_PLANNERS, "straight_line"}
    assert isinstance(make_planner("straight_line"), StraightLinePlanner)
    tuned = PlannerSettings(range_m=2.0)
    for name in OMPL_PLANNERS:
        planner = make_planner(name, tuned)
        assert planner.name == name and planner.settings.range_m == 2.0


def test_an_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown planner 'astar'; known: informed_rrt_star, "
                                         "rrt_connect, aorrtc, bit_star, straight_line"):
        make_planner("astar")
