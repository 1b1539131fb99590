"""The state box around a leg and the intermediate goal at its edge."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shipped_settings

from avoidd.planning.collision import Bounds
from avoidd.planning.state_box import intermediate_goal, state_box

S = shipped_settings.planner()
START = (0.0, 0.0, -1.5)


def test_a_short_leg_is_centred_in_the_box():
    b = state_box(START, (6.0, 2.0, -2.5), S)
    np.testing.assert_allclose((b.lo + b.hi) / 2, [3.0, 1.0, -2.0])
    np.testing.assert_allclose(b.hi - b.lo, S.state_box_m)


def test_a_long_leg_keeps_the_start_near_one_face_and_reaches_toward_the_goal():
    b = state_box(START, (50.0, -30.0, -1.5), S)
    np.testing.assert_allclose(b.hi - b.lo, S.state_box_m)
    assert b.lo[0] == pytest.approx(-1.0) and b.hi[0] == pytest.approx(19.0)
    assert b.hi[1] == pytest.approx(1.0) and b.lo[1] == pytest.approx(-19.0)
    assert b.contains(START)[0]


def test_altitude_limits_move_then_cut_the_box():
    low = shipped_settings.planner(min_down_m=-30.0, max_down_m=-0.8)
    b = state_box((0.0, 0.0, -1.0), (5.0, 0.0, -1.0), low)
    assert b.hi[2] == pytest.approx(-0.8) and b.lo[2] == pytest.approx(-4.8)
    band = shipped_settings.planner(min_down_m=-3.0, max_down_m=-1.0)
    b = state_box(START, (5.0, 0.0, -1.5), band)
    assert (b.lo[2], b.hi[2]) == (pytest.approx(-3.0), pytest.approx(-1.0))


def test_the_fence_bounds_the_box_and_its_states():
    fenced = shipped_settings.planner(fence_radius_m=6.0)
    b = state_box(START, (30.0, 0.0, -1.5), fenced)
    assert b.fence_radius_m == 6.0 and b.hi[0] <= 6.0 and b.lo[0] >= -6.0
    assert not b.contains((5.0, 5.0, -1.5))[0] and b.contains((5.0, 0.0, -1.5))[0]


def test_a_goal_inside_is_kept():
    b = state_box(START, (6.0, 2.0, -2.0), S)
    assert intermediate_goal(START, (6.0, 2.0, -2.0), b, S.half_extents_yawfree) == \
        (6.0, 2.0, -2.0)


def test_a_goal_outside_becomes_the_exit_of_the_line():
    goal = (50.0, 10.0, -1.5)
    b = state_box(START, goal, S)
    m = np.array(S.half_extents_yawfree)
    p = np.array(intermediate_goal(START, goal, b, S.half_extents_yawfree))
    assert p[0] == pytest.approx(b.hi[0] - m[0])
    assert p[1] == pytest.approx(p[0] * 10.0 / 50.0)  # on the start-goal line
    assert np.all(p >= b.lo + m - 1e-9) and np.all(p <= b.hi - m + 1e-9)


def test_the_exit_respects_the_fence():
    b = Bounds(np.array([-10.0, -10.0, -3.5]), np.array([10.0, 10.0, 0.5]), fence_radius_m=5.0)
    p = intermediate_goal(START, (20.0, 0.0, -1.5), b, (0.5, 0.5, 0.25))
    assert math.hypot(p[0], p[1]) == pytest.approx(4.5) and p[1] == pytest.approx(0.0)


def test_a_start_outside_aims_at_the_goal_clipped_in():
    b = Bounds(np.array([0.0, 0.0, -3.0]), np.array([10.0, 10.0, 0.0]))
    p = intermediate_goal((-5.0, 5.0, -1.0), (20.0, 5.0, -1.0), b, (0.5, 0.5, 0.25))
    assert p == pytest.approx((9.5, 5.0, -1.0))
