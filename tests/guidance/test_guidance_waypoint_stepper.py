"""The thesis's guidance: one position-only waypoint at a time; and the follower factory."""

import math

import pytest

from avoidd.guidance.follower import make_follower
from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.guidance.waypoint_stepper import WaypointStepper
from avoidd.planning.base import Path

PATH = Path(((0, 0, -5), (4, 0, -5), (4, 3, -5)))


def _toward(here, target, step_m):
    d = math.dist(here, target)
    k = 1.0 if d <= step_m else step_m / d
    return tuple(h + (t - h) * k for h, t in zip(here, target))


def test_each_waypoint_is_sent_until_the_vehicle_is_within_the_acceptance_radius():
    stepper = WaypointStepper(PATH)
    here = PATH.points[0]
    sent = []
    for _ in range(500):
        sp = stepper.step(here, 0.1)
        assert sp.velocity_ned is None  # position only
        sent.append((here, sp.position_ned))
        if stepper.done:
            break
        here = _toward(here, sp.position_ned, 0.1)
    assert stepper.done and stepper.remaining_m == 0.0
    targets = [t for _, t in sent]
    assert targets[0] == (4, 0, -5) and targets[-1] == (4, 3, -5)
    switch = targets.index((4, 3, -5))
    assert all(math.dist(h, (4, 0, -5)) > 0.15 for h, _ in sent[:switch])
    assert math.dist(sent[switch][0], (4, 0, -5)) <= 0.15
    assert math.dist(sent[-1][0], (4, 3, -5)) <= 0.15


def test_yaw_faces_the_current_waypoint_and_limits_are_ignored():
    stepper = WaypointStepper(PATH, yaw_rad=1.0)
    stepper.set_speed(10.0)
    stepper.set_free_limit(0.0)
    assert stepper.step((0, 0, -5), 0.1).yaw_rad == pytest.approx(0.0)
    assert stepper.step((3.7, 0, -5), 0.1).yaw_rad == pytest.approx(0.0)  # kept, too close
    assert stepper.step((4.0, 0.1, -5), 0.1).yaw_rad == pytest.approx(math.pi / 2)
    assert stepper.remaining_m == pytest.approx(2.9)
    assert stepper.length_m == pytest.approx(7.0)


def test_make_follower_builds_either_mode():
    limits = FollowerLimits(3.0, 2.0)
    smooth = make_follower(PATH, "smooth", limits, 0.0, (1.0, 0.0, 0.0), start_near=(1, 0, -5))
    assert isinstance(smooth, PathFollower) and smooth.remaining_m == pytest.approx(6.0)
    thesis = make_follower(PATH, "thesis", limits, 0.0, (0.0, 0.0, 0.0), accept_m=0.5)
    assert isinstance(thesis, WaypointStepper) and thesis.accept_m == 0.5
    assert thesis.step((3.6, 0.0, -5), 0.1).position_ned == (4, 3, -5)
    with pytest.raises(ValueError):
        make_follower(PATH, "fast", limits, 0.0, (0.0, 0.0, 0.0))
