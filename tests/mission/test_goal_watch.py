"""The GoalWatch tells the GCS's guided target from avoidd's own and ArduPilot's own holds,
and check_goal refuses a goal out of bounds with the limit it breaks."""

from __future__ import annotations

from avoidd.mavlink.setpoints import Setpoint
from avoidd.mission.gcs_goal import GoalWatch, check_goal
from avoidd.mission.steps import Bounds

HERE = (0.0, 0.0, -5.0)
STILL = (0.0, 0.0, 0.0)
BOUNDS = Bounds(home=(0.0, 0.0, 0.0), max_leg_m=300.0, ceiling_m=30.0, radius_m=100.0)


def test_a_target_nobody_on_board_set_is_a_goal_once() -> None:
    watch = GoalWatch(2.0)
    goal = (20.0, 5.0, -5.0)
    assert watch.reported(goal, HERE, STILL, 1.0) == goal
    assert watch.reported((20.3, 5.0, -5.0), HERE, STILL, 1.5) is None  # the same, again
    assert watch.reported((40.0, 5.0, -5.0), HERE, STILL, 2.0) == (40.0, 5.0, -5.0)


def test_our_own_position_setpoints_are_not_goals_while_they_may_be_reported() -> None:
    watch = GoalWatch(2.0)
    ours = (10.0, 0.0, -5.0)
    watch.sent(Setpoint(ours, None), 0.0)  # a position alone: ArduPilot reports it
    assert watch.reported((10.2, 0.1, -5.0), HERE, STILL, 1.0) is None
    assert watch.reported(ours, HERE, STILL, 10.0) is None  # still the one it holds
    watch.sent(Setpoint(ours), 11.0)  # a target with a velocity replaces it
    assert watch.reported(ours, HERE, STILL, 20.0) == ours  # long after: someone else's


def test_a_position_with_velocity_is_never_reported_so_not_remembered() -> None:
    watch = GoalWatch(2.0)
    watch.sent(Setpoint((10.0, 0.0, -5.0)), 0.0)  # zero velocity: not reported by ArduPilot
    assert watch.reported((10.0, 0.0, -5.0), HERE, STILL, 0.5) == (10.0, 0.0, -5.0)


def test_a_target_within_the_stopping_distance_is_the_autopilots_own_hold() -> None:
    watch = GoalWatch(2.0)
    assert watch.reported((1.5, 0.0, -5.0), HERE, STILL, 0.0) is None
    fast = (4.0, 0.0, 0.0)  # 4 m/s: stops within 2 + 16 / 4 = 6 m
    assert watch.reported((5.5, 0.0, -5.0), HERE, fast, 0.0) is None
    assert watch.reported((7.0, 0.0, -5.0), HERE, fast, 0.0) == (7.0, 0.0, -5.0)


def test_check_goal_names_the_limit_broken() -> None:
    assert check_goal((20.0, 0.0, -5.0), HERE, BOUNDS) is None
    assert "ceiling" in check_goal((20.0, 0.0, -50.0), HERE, BOUNDS)
    assert "below 0.5 m above home" in check_goal((20.0, 0.0, 0.0), HERE, BOUNDS)
    assert "fence" in check_goal((150.0, 0.0, -5.0), HERE, BOUNDS)
    far = Bounds(home=(0.0, 0.0, 0.0), max_leg_m=50.0, ceiling_m=30.0)
    assert "max_leg_m" in check_goal((80.0, 0.0, -5.0), HERE, far)
    assert "not finite" in check_goal((float("nan"), 0.0, -5.0), HERE, BOUNDS)
