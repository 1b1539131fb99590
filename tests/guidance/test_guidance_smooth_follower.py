"""The smooth follower's speed, corners, seen-free limit and start: flown by a simulated vehicle
that sits on the reference, or lags behind it to first order."""

import math

import pytest

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.guidance.rounded_path import corner_radius
from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import Path
from avoidd.planning.polyline import project

DT = 0.05
A = 2.0


def _fly(follower: PathFollower, steps: int = 4000, lag_s: float = 0.0,
         until_done: bool = True, here: tuple | None = None) -> list[Setpoint]:
    here = here or follower.path.points[0]
    setpoints = []
    for _ in range(steps):
        sp = follower.step(here, DT)
        setpoints.append(sp)
        k = 1.0 if lag_s == 0.0 else min(1.0, DT / lag_s)
        here = tuple(h + (p - h) * k for h, p in zip(here, sp.position_ned))
        if until_done and follower.done:
            break
    return setpoints


def _speeds(sps: list[Setpoint]) -> list[float]:
    return [math.hypot(*sp.velocity_ned) for sp in sps]


def _accels(sps: list[Setpoint]) -> list[float]:
    return [math.dist(a.velocity_ned, b.velocity_ned) / DT for a, b in zip(sps, sps[1:])]


def test_a_straight_path_reaches_cruise_and_ends_at_rest_at_its_end():
    path = Path(((0, 0, -5), (30, 0, -5)))
    follower = PathFollower(path, FollowerLimits(4.0, A))
    sps = _fly(follower)
    speeds = _speeds(sps)
    assert max(speeds) == pytest.approx(4.0)
    assert follower.done and speeds[-1] == 0.0
    assert sps[-1].position_ned == pytest.approx((30, 0, -5))
    assert max(_accels(sps)) <= A + 1e-6
    assert follower.profile.speed_at(15.0) == pytest.approx(4.0)
    assert follower.profile.speed_at(30.0) == 0.0


@pytest.mark.parametrize("lag_s", [0.0, 0.3])
def test_a_right_angle_corner_is_taken_slowly_within_the_accel_limit(lag_s):
    path = Path(((0, 0, -5), (10, 0, -5), (10, 10, -5)))
    limits = FollowerLimits(3.0, A)
    sps = _fly(PathFollower(path, limits), lag_s=lag_s)
    near_corner = [math.hypot(*sp.velocity_ned) for sp in sps
                   if math.dist(sp.position_ned[:2], (10, 0)) < 0.2]
    tangent_circle_r = 5.0 / math.tan(math.pi / 4)  # within half the shorter segment
    used_r = corner_radius(math.pi / 2, 10.0, limits.corner_cut_m)
    assert used_r <= tangent_circle_r
    assert near_corner and max(near_corner) <= math.sqrt(A * used_r) + 1e-6
    assert max(near_corner) < 0.3 * limits.speed_m_s  # "a 90 degree corner gets a low speed"
    assert max(_accels(sps)) <= A * 1.01
    assert max(project(path.points, sp.position_ned)[1] for sp in sps) <= 0.1 + 1e-9


def test_a_slight_kink_is_taken_at_nearly_cruise_speed():
    kink = math.radians(5)
    path = Path(((0, 0, -5), (10, 0, -5), (20, 10 * math.tan(kink), -5)))
    sps = _fly(PathFollower(path, FollowerLimits(3.0, A)))
    mid = [math.hypot(*sp.velocity_ned) for sp in sps if 5 < sp.position_ned[0] < 15]
    assert min(mid) >= 0.95 * 3.0
    assert max(_accels(sps)) <= A * 1.01


def test_a_reversal_stops_at_the_vertex_and_turns_there():
    path = Path(((0, 0, -5), (10, 0, -5), (2, 0.1, -5)))
    sps = _fly(PathFollower(path, FollowerLimits(3.0, A)))
    at_vertex = [math.hypot(*sp.velocity_ned) for sp in sps if sp.position_ned[0] > 9.99]
    assert min(at_vertex) < 0.05
    assert max(_accels(sps)) <= A * 1.01
    assert sps[-1].position_ned == pytest.approx((2, 0.1, -5))


def test_the_reference_stops_short_of_the_seen_free_limit_until_it_is_raised():
    path = Path(((0, 0, -5), (20, 0, -5)))
    follower = PathFollower(path, FollowerLimits(3.0, A))
    follower.set_free_limit(5.0)
    held = _fly(follower, steps=200, until_done=False)
    assert max(sp.position_ned[0] for sp in held) <= 5.0
    assert held[-1].position_ned[0] == pytest.approx(4.9)
    assert _speeds(held)[-1] == 0.0 and not follower.done
    assert max(_accels(held)) <= A + 1e-6
    for s in (0.0, 2.0, 4.0, 4.8):
        assert follower.profile.limit_at(s) <= math.sqrt(2 * A * max(0.0, 5.0 - s - 0.1)) + 1e-9
    follower.set_free_limit(math.inf)
    rest = _fly(follower, here=held[-1].position_ned)
    assert follower.done and rest[-1].position_ned == pytest.approx((20, 0, -5))
    assert max(_accels(held[-1:] + rest)) <= A + 1e-6


def test_a_free_limit_that_moves_forward_keeps_the_reference_behind_it():
    path = Path(((0, 0, -5), (20, 0, -5)))
    follower = PathFollower(path, FollowerLimits(3.0, A))
    here = path.points[0]
    for i in range(400):
        free = 3.0 + 0.05 * i  # seen free 3 m ahead of the start, growing at 1 m/s
        follower.set_free_limit(free)
        here = follower.step(here, DT).position_ned
        assert here[0] <= free - 0.1 + 1e-9
    assert follower.done


def test_a_free_limit_behind_the_reference_stops_it_where_it_is():
    path = Path(((0, 0, -5), (20, 0, -5)))
    follower = PathFollower(path, FollowerLimits(3.0, A))
    sps = _fly(follower, steps=60, until_done=False)
    follower.set_free_limit(1.0)
    sp = follower.step(sps[-1].position_ned, DT)
    assert sp.position_ned == sps[-1].position_ned and sp.velocity_ned == (0.0, 0.0, 0.0)


def test_lowering_the_speed_slows_down_at_the_accel_limit():
    path = Path(((0, 0, -5), (40, 0, -5)))
    follower = PathFollower(path, FollowerLimits(4.0, A))
    fast = _fly(follower, steps=100, until_done=False)
    follower.set_speed(1.0)
    slow = _fly(follower, steps=40, until_done=False, here=fast[-1].position_ned)
    assert _speeds(fast)[-1] == pytest.approx(4.0) and _speeds(slow)[-1] == pytest.approx(1.0)
    assert max(_accels(fast[-1:] + slow)) <= A + 1e-6


def test_start_near_starts_at_the_closest_point_of_the_first_two_metres():
    straight = Path(((0, 0, -5), (10, 0, -5)))
    limits = FollowerLimits(3.0, A)
    assert PathFollower(straight, limits, start_near=(1.2, 0.5, -5)).remaining_m == \
        pytest.approx(8.8)
    assert PathFollower(straight, limits, start_near=(6.0, 0.0, -5)).remaining_m == \
        pytest.approx(8.0)
    assert PathFollower(straight, limits, start_near=(-1.0, 0.0, -5)).remaining_m == \
        pytest.approx(10.0)
    # Around a corner 1 m in: the closest point is on the second leg, 1.8 m along.
    bent = Path(((0, 0, -5), (1, 0, -5), (1, 5, -5)))
    follower = PathFollower(bent, limits, start_near=(1.1, 0.8, -5))
    assert follower.remaining_m == pytest.approx(6.0 - 1.8)
    assert follower.step((1.1, 0.8, -5), DT).position_ned[1] == pytest.approx(0.8, abs=0.01)
