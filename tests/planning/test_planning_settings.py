"""Planner settings from the config, and the registry of planners by name."""

from __future__ import annotations

import math
from dataclasses import fields

import pytest
import shipped_settings

from avoidd.config import PlanningConfig, config_from_mapping, default_config
from avoidd.planning.registry import PLANNERS, make_planner, planner_kind
from avoidd.planning.settings import OMPL_PLANNERS
from avoidd.planning.straight_line import StraightLinePlanner
from avoidd.settings_from_config import planner_settings


def test_the_shipped_defaults_follow_the_thesis():
    s = planner_settings(default_config())
    assert s.planner == "informed_rrt_star" and s.staged
    assert s.box_size_m == (0.8, 0.8, 0.5) and s.state_box_m == (20.0, 20.0, 4.0)
    assert (s.range_m, s.rewire_factor, s.repair_radius_m) == (4.0, 1.5, 1.5)
    assert (s.feasible_budget_s, s.refine_budget_s, s.check_step_m) == (0.08, 0.1, 0.05)
    assert (s.min_down_m, s.max_down_m, s.fence_radius_m) == (-30.0, -0.8, None)


def test_thesis_mode_gives_the_planner_its_whole_budget_unstaged():
    s = planner_settings(config_from_mapping({"guidance": {"mode": "thesis"}}))
    assert not s.staged and s.refine_budget_s == 0.0 and s.footprint == "disc"
    assert s.feasible_budget_s == default_config().planning.thesis_solve_s


def test_the_yaw_free_box_holds_the_drone_at_every_heading():
    hx, hy, hz = shipped_settings.planner().half_extents_yawfree
    assert hx == hy == pytest.approx(math.hypot(0.8, 0.8) / 2)
    assert hz == 0.25


def test_the_config_offers_exactly_the_registered_planners():
    rule = {f.name: f for f in fields(PlanningConfig)}["planner"].metadata["rule"]
    assert rule.choices == tuple(PLANNERS)
    assert set(PLANNERS) == {*OMPL_PLANNERS, StraightLinePlanner.name}


def test_each_planner_says_what_it_needs():
    for name in OMPL_PLANNERS:
        assert planner_kind(name).needs_map and planner_kind(name).own_process
    line = planner_kind(StraightLinePlanner.name)
    assert not line.needs_map and not line.own_process


def test_every_name_makes_its_planner():
    tuned = shipped_settings.planner(range_m=2.0)
    assert isinstance(make_planner(StraightLinePlanner.name, tuned), StraightLinePlanner)
    for name in OMPL_PLANNERS:
        planner = make_planner(name, tuned)
        assert planner.name == name and planner.settings.range_m == 2.0


def test_an_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown planner 'astar'; known: informed_rrt_star, "
                                         "rrt_connect, aorrtc, bit_star, straight_line"):
        planner_kind("astar")
