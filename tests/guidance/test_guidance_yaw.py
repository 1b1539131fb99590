"""Yaw of the smooth follower: toward the path a little ahead, at a limited rate, the short
way round, turning in place when it may not move yet, and kept at the end."""

import math

import pytest

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.guidance.yaw import heading_of, turn_toward, wrap
from avoidd.planning.base import Path

DT = 0.05


def _fly(follower: PathFollower, steps: int = 2000):
    here = follower.path.points[0]
    setpoints = []
    for _ in range(steps):
        sp = follower.step(here, DT)
        setpoints.append(sp)
        here = sp.position_ned
        if follower.done:
            break
    return setpoints


def _max_rate_deg_s(yaws: list[float]) -> float:
    return max(abs(math.degrees(wrap(b - a))) / DT for a, b in zip(yaws, yaws[1:]))


def test_yaw_follows_an_l_path_turning_into_the_corner_before_it():
    path = Path(((0, 0, -5), (10, 0, -5), (10, 10, -5)))  # north, then east
    sps = _fly(PathFollower(path, FollowerLimits(3.0, 2.0, yaw_rate_deg_s=60.0), yaw_rad=0.0))
    yaws = [sp.yaw_rad for sp in sps]
    assert _max_rate_deg_s(yaws) <= 60.0 + 1e-6
    first_leg = [sp.yaw_rad for sp in sps if sp.position_ned[0] < 8.0]
    assert all(y == pytest.approx(0.0) for y in first_leg)
    # Still on the first leg, short of the corner, the camera already looks into it.
    before = [sp.yaw_rad for sp in sps if sp.position_ned[0] > 9.7 and sp.position_ned[1] == 0]
    assert before and before[-1] > math.radians(10)
    second_leg = [sp.yaw_rad for sp in sps if sp.position_ned[1] > 3.0]
    assert all(y == pytest.approx(math.pi / 2) for y in second_leg)
    assert yaws[-1] == pytest.approx(math.pi / 2)


def test_hovering_north_with_a_path_south_turns_in_place_while_it_may_not_move():
    path = Path(((0, 0, -5), (-10, 0, -5)))
    follower = PathFollower(path, FollowerLimits(3.0, 2.0), yaw_rad=0.0)
    follower.set_free_limit(0.0)
    sps = [follower.step((0, 0, -5), DT) for _ in range(60)]  # 3 s
    assert all(sp.position_ned == (0, 0, -5) and sp.velocity_ned == (0, 0, 0) for sp in sps)
    yaws = [0.0] + [sp.yaw_rad for sp in sps]
    assert _max_rate_deg_s(yaws) <= 90.0 + 1e-6
    assert abs(wrap(yaws[-1] - math.pi)) < 1e-9  # facing south
    assert abs(wrap(sps[20].yaw_rad)) == pytest.approx(math.radians(94.5))  # turning, not there


def test_yaw_turns_toward_the_path_before_the_reference_picks_up_speed():
    path = Path(((0, 0, -5), (0, -10, -5)))  # due west
    follower = PathFollower(path, FollowerLimits(3.0, 2.0), yaw_rad=0.0)
    sp = follower.step((0, 0, -5), DT)
    assert sp.yaw_rad == pytest.approx(-math.radians(4.5))


def test_yaw_goes_the_short_way_across_south():
    # South-west to south-east: heading from -170 to +170 degrees through 180, not 0.
    path = Path(((0, 0, -5), (-10, -10 * math.tan(math.radians(10)), -5),
                 (-20, 0, -5)))
    sps = _fly(PathFollower(path, FollowerLimits(3.0, 2.0), yaw_rad=math.radians(-170)))
    yaws = [sp.yaw_rad for sp in sps]
    assert all(abs(y) >= math.radians(169) for y in yaws)
    assert yaws[-1] == pytest.approx(math.radians(170))


def test_the_last_yaw_is_kept_at_the_end_and_a_vertical_path_keeps_the_yaw():
    path = Path(((0, 0, -5), (0, 5, -5)))
    follower = PathFollower(path, FollowerLimits(3.0, 2.0), yaw_rad=math.pi / 2)
    _fly(follower)
    assert follower.done
    assert follower.step((0, 5, -5), DT).yaw_rad == pytest.approx(math.pi / 2)
    climb = PathFollower(Path(((0, 0, -1), (0, 0, -5))), FollowerLimits(1.0, 1.0), yaw_rad=1.0)
    assert all(sp.yaw_rad == 1.0 for sp in _fly(climb))
    assert PathFollower(Path(((0, 0, -1), (0, 0, -5))), FollowerLimits(1.0, 1.0)).step(
        (0, 0, -1), DT).yaw_rad is None


def test_yaw_helpers():
    assert wrap(3 * math.pi) == pytest.approx(-math.pi)
    assert turn_toward(math.radians(170), math.radians(-170), math.radians(5)) == \
        pytest.approx(math.radians(175))
    assert turn_toward(0.0, 0.1, 1.0) == pytest.approx(0.1)
    assert heading_of((0.0, 0.0, 1.0)) is None
    assert heading_of((0.0, 1.0, 0.5)) == pytest.approx(math.pi / 2)
