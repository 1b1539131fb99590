import math

import pytest

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.planning.base import Path
from avoidd.planning.polyline import project


def _fly(follower: PathFollower, dt: float = 0.05, lag: float = 0.0, steps: int = 2000):
    """A vehicle that tracks the reference perfectly, or `lag` metres behind it."""
    setpoints = []
    here = follower.path.points[0]
    for _ in range(steps):
        sp = follower.step(here, dt)
        setpoints.append(sp)
        if lag == 0.0:
            here = sp.position_ned
        if follower.done and math.dist(here, follower.path.points[-1]) < 1e-6:
            break
    return setpoints


def test_speed_and_acceleration_limits_and_arrival_at_rest():
    path = Path(((0, 0, -5), (20, 0, -5), (20, 10, -5)))
    sps = _fly(PathFollower(path, FollowerLimits(speed_m_s=3.0, accel_m_s2=2.0)))
    speeds = [math.hypot(*sp.velocity_ned) for sp in sps]
    assert max(speeds) == pytest.approx(3.0, abs=1e-6)
    accels = [(b - a) / 0.05 for a, b in zip(speeds, speeds[1:])]
    assert max(accels) <= 2.0 + 1e-6
    assert sps[-1].position_ned == pytest.approx((20, 10, -5))
    assert speeds[-1] == pytest.approx(0.0, abs=1e-9)
    # Every reference point lies on the path, but for the corner, rounded within its cut.
    assert all(abs(sp.position_ned[1]) < 1e-9 or abs(sp.position_ned[0] - 20) < 1e-9
               or project(path.points, sp.position_ned)[1] <= 0.1 + 1e-9 for sp in sps)


def test_yaw_faces_direction_of_travel():
    path = Path(((0, 0, -5), (0, 10, -5)))  # due east
    sps = _fly(PathFollower(path, FollowerLimits(3.0, 2.0), yaw_rad=0.0))
    # 90 degrees at the default 90 deg/s: turned within a second (20 steps), then held.
    moving = [sp for sp in sps[20:] if math.hypot(*sp.velocity_ned) > 1.0]
    assert moving and all(sp.yaw_rad == pytest.approx(math.pi / 2) for sp in sps[20:])


def test_reference_waits_for_a_lagging_vehicle():
    path = Path(((0, 0, -5), (50, 0, -5)))
    follower = PathFollower(path, FollowerLimits(5.0, 3.0, max_lead_m=2.0))
    sps = _fly(follower, lag=1.0, steps=400)  # the vehicle never moves from the start
    assert max(sp.position_ned[0] for sp in sps) <= 2.0 + 5.0 * 0.05
    assert not follower.done


def test_a_path_started_in_motion_keeps_the_speed_along_it():
    path = Path(((0, 0, -5), (30, 0, -5)))
    moving = PathFollower(path, FollowerLimits(4.0, 2.0), velocity_ned=(3.0, 1.0, 0.0))
    assert math.hypot(*moving.step((0, 0, -5), 0.05).velocity_ned) == pytest.approx(3.1)
    backwards = PathFollower(path, FollowerLimits(4.0, 2.0), velocity_ned=(-3.0, 0.0, 0.0))
    assert math.hypot(*backwards.step((0, 0, -5), 0.05).velocity_ned) == pytest.approx(0.1)
    fast = PathFollower(path, FollowerLimits(4.0, 2.0), velocity_ned=(9.0, 0.0, 0.0))
    assert math.hypot(*fast.step((0, 0, -5), 0.05).velocity_ned) == pytest.approx(4.0)


def _lagging_vehicle(follower: PathFollower, tau_s: float, steps: int, dt: float = 0.05):
    """A vehicle whose velocity follows the feed-forward with a first-order lag `tau_s`, as
    a copter's does while it speeds up: (setpoints, the vehicle's velocities)."""
    here, vel, setpoints, velocities = follower.path.points[0], (0.0, 0.0, 0.0), [], []
    for _ in range(steps):
        sp = follower.step(here, dt, vel)
        setpoints.append(sp)
        velocities.append(vel)
        vel = tuple(v + (ff - v) * dt / tau_s for v, ff in zip(vel, sp.velocity_ned))
        here = tuple(p + v * dt for p, v in zip(here, vel))
    return setpoints, velocities


def test_the_reference_is_never_much_faster_than_the_vehicle():
    # Speeding up behind a reference at 2 m/s^2, a vehicle 0.4 s slow lags it by 0.8 m/s; a
    # dead daemon's last target would take it up to that speed. Held to 0.5 m/s above
    # the vehicle's (plus one step of acceleration), it still reaches the cruise.
    path = Path(((0, 0, -2), (60, 0, -2)))
    limits = FollowerLimits(3.0, 2.0, speed_excess_m_s=0.5)
    sps, vels = _lagging_vehicle(PathFollower(path, limits), 0.4, 200)
    excess = [sp.velocity_ned[0] - v[0] for sp, v in zip(sps, vels)]
    assert max(excess) <= 0.5 + 2.0 * 0.05 + 1e-9
    free_sps, free_vels = _lagging_vehicle(PathFollower(path, FollowerLimits(3.0, 2.0)), 0.4,
                                           200)
    assert max(sp.velocity_ned[0] - v[0] for sp, v in zip(free_sps, free_vels)) > 0.75
    # Cruise is reached 0.35 s later than unlimited, and 5 s on the reference is 0.34 m
    # behind (0.11 s at cruise): speeding up, not flying, is what is slowed.
    at_cruise = [i for i, sp in enumerate(sps) if sp.velocity_ned[0] >= 3.0 - 1e-9]
    free_at_cruise = [i for i, sp in enumerate(free_sps) if sp.velocity_ned[0] >= 3.0 - 1e-9]
    assert at_cruise and (at_cruise[0] - free_at_cruise[0]) * 0.05 <= 0.4
    assert 0.0 < free_sps[100].position_ned[0] - sps[100].position_ned[0] < 0.4


def test_a_vehicle_that_keeps_up_flies_the_same_reference():
    # Tracking perfectly, its speed is the reference's, one step of acceleration below the
    # limit: nothing changes.
    path = Path(((0, 0, -5), (20, 0, -5), (20, 10, -5)))
    limits = FollowerLimits(3.0, 2.0, speed_excess_m_s=0.5)
    free, held = PathFollower(path, limits), PathFollower(path, limits)
    here, vel = path.points[0], (0.0, 0.0, 0.0)
    for _ in range(400):
        a, b = free.step(here, 0.05), held.step(here, 0.05, vel)
        assert a == b
        here, vel = b.position_ned, b.velocity_ned
    assert held.done


def test_a_vehicle_velocity_that_is_not_finite_is_ignored():
    path = Path(((0, 0, -5), (20, 0, -5)))
    limits = FollowerLimits(3.0, 2.0, speed_excess_m_s=0.5)
    follower = PathFollower(path, limits, velocity_ned=(2.0, 0.0, 0.0))
    sp = follower.step((0, 0, -5), 0.05, (math.nan, 0.0, 0.0))
    assert sp.velocity_ned[0] == pytest.approx(2.1)
    # Flying away from the path's direction counts as no speed along it.
    follower = PathFollower(path, limits, velocity_ned=(2.0, 0.0, 0.0))
    assert follower.step((0, 0, -5), 0.05, (-3.0, 0.0, 0.0)).velocity_ned[0] == \
        pytest.approx(0.6)
