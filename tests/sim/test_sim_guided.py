"""GUIDED: SET_POSITION_TARGET_LOCAL_NED handling, limits, timeouts, frames, yaw."""

from __future__ import annotations

import math

import numpy as np
from sim_testing import POS_VEL, POSITION_ONLY, VELOCITY_ONLY, World

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode

WITH_YAW = POSITION_ONLY & ~0x400  # MAVLink: type_mask bit 10 clear = use yaw
WITH_YAW_RATE = POSITION_ONLY & ~0x800  # bit 11 clear = use yaw_rate


def _track(world: World, since: float) -> np.ndarray:
    """Columns t, n, e, d, vn, ve, vd, yaw of the true track after `since`."""
    return np.array([(s.t_s, s.north_m, s.east_m, s.down_m, s.vn_m_s, s.ve_m_s, s.vd_m_s,
                      s.yaw_rad) for s in world.vehicle.track if s.t_s >= since])


def _flying(alt_m: float = 10.0, **options) -> tuple[World, object]:
    world = World(ekf_ready_s=0.5, **options)
    gcs = world.link()
    world.flying_guided(gcs, alt_m)
    return world, gcs


def test_position_target_reached_within_speed_and_accel_limits() -> None:
    world, gcs = _flying()
    start = world.now
    gcs.setpoint(POSITION_ONLY, pos=(40.0, 30.0, -10.0))
    assert world.run_until(lambda: math.dist(
        (world.vehicle.truth.north_m, world.vehicle.truth.east_m), (40, 30)) < 0.1, 30.0)
    world.run(5.0)
    tr = _track(world, start)
    speed_xy = np.hypot(tr[:, 4], tr[:, 5])
    acc = np.diff(tr[:, 4:7], axis=0) / np.diff(tr[:, 0])[:, None]
    assert 4.9 < speed_xy.max() <= 5.0 + 0.05  # reaches, and respects, max_speed_xy_m_s
    assert np.hypot(acc[:, 0], acc[:, 1]).max() <= 3.0 + 0.1  # max_accel_m_s2
    jerk = np.diff(acc, axis=0) / np.diff(tr[1:, 0])[:, None]
    assert np.abs(jerk).max() <= 10.0 * 1.2  # max_jerk_m_s3 (10 Hz finite differences)
    along = (tr[:, 1] * 40 + tr[:, 2] * 30) / 50.0
    assert along.max() - 50.0 < 0.1  # no real overshoot
    assert math.dist(tr[-1, 1:4], (40, 30, -10)) < 0.05
    # 50 m at 5 m/s with 3 m/s^2 ramps: 10 s plus ~2 s of ramps; no crawling either
    arrival = tr[np.argmax(np.hypot(tr[:, 1] - 40, tr[:, 2] - 30) < 0.5), 0] - start
    assert 10.0 < arrival < 14.0


def test_climb_and_descent_speed_limits() -> None:
    world, gcs = _flying(alt_m=5.0)
    start = world.now
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -25.0))
    world.run(12.0)
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -5.0))
    world.run(18.0)
    tr = _track(world, start)
    assert 2.4 < -tr[:, 6].min() <= 2.5 + 0.03  # max_speed_up_m_s
    assert 1.4 < tr[:, 6].max() <= 1.5 + 0.03  # max_speed_down_m_s
    assert abs(tr[-1, 3] + 5.0) < 0.05


def test_setpoints_ignored_outside_guided() -> None:
    world, gcs = _flying()
    assert gcs.set_mode(CopterMode.LOITER) == mavlink.MAV_RESULT_ACCEPTED
    world.run(2.0)
    held = world.vehicle.truth
    for _ in range(50):
        gcs.setpoint(POSITION_ONLY, pos=(20.0, 0.0, -10.0))
        gcs.setpoint(VELOCITY_ONLY, vel=(3.0, 0.0, 0.0))
        world.run(0.1)
    now = world.vehicle.truth
    assert math.dist((held.north_m, held.east_m, held.down_m),
                     (now.north_m, now.east_m, now.down_m)) < 0.05
    assert len(world.vehicle.setpoints_received) == 100  # recorded although ignored
    assert now.setpoints_received == 100


def test_setpoints_ignored_on_the_ground_in_guided() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    gcs.set_mode(CopterMode.GUIDED)
    gcs.arm()
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    world.run(3.0)
    assert world.vehicle.truth.landed and world.vehicle.truth.down_m == 0.0


def test_last_position_target_held_after_setpoints_stop() -> None:
    world, gcs = _flying()
    for i in range(20):
        gcs.setpoint(POSITION_ONLY, pos=(i * 0.5, 0.0, -10.0))
        world.run(0.1)
    last_sent = world.now
    world.run(40.0)  # far beyond guid_timeout_s: position targets never time out
    tr = _track(world, last_sent + 10.0)
    assert np.abs(tr[:, 1] - 9.5).max() < 0.05
    assert np.abs(tr[:, 2]).max() < 0.05 and np.abs(tr[:, 3] + 10).max() < 0.05


def test_velocity_target_stops_after_guid_timeout() -> None:
    world, gcs = _flying()
    gcs.setpoint(VELOCITY_ONLY, vel=(2.0, 0.0, 0.0))
    sent = world.now
    world.run(2.9)
    assert abs(world.vehicle.truth.vn_m_s - 2.0) < 0.05  # still flying at 2.9 s
    world.run(3.1)
    assert abs(world.vehicle.truth.vn_m_s) < 0.15  # braked within 3 s of the timeout
    world.run(4.0)
    tr = _track(world, sent + 8.0)
    assert np.abs(tr[:, 4]).max() < 0.02  # stopped ...
    world.run(20.0)
    assert abs(world.vehicle.truth.north_m - tr[-1, 1]) < 0.05  # ... and holding
    stop_n = tr[-1, 1]
    # 3 s at 2 m/s after the ramp, plus braking from 2 m/s: roughly 6.5-7.5 m
    assert 6.0 < stop_n < 8.0


def test_velocity_target_kept_alive_by_resending() -> None:
    world, gcs = _flying()
    for _ in range(60):
        gcs.setpoint(VELOCITY_ONLY, vel=(0.0, -1.5, 0.0))
        world.run(0.1)
    assert abs(world.vehicle.truth.ve_m_s + 1.5) < 0.05


def test_position_with_velocity_feed_forward() -> None:
    world, gcs = _flying()
    start = world.now
    for i in range(60):  # a target moving north at 2 m/s, with its velocity
        gcs.setpoint(POS_VEL, pos=(i * 0.2, 0.0, -10.0), vel=(2.0, 0.0, 0.0))
        world.run(0.1)
    tr = _track(world, start + 3.0)
    lag = np.array([t - start for t in tr[:, 0]]) * 2.0 - tr[:, 1]
    assert np.abs(tr[:, 4] - 2.0).max() < 0.1
    assert np.abs(lag).max() < 0.5  # tracks the moving target closely


def test_bad_frame_stops_the_vehicle() -> None:
    world, gcs = _flying()
    gcs.setpoint(VELOCITY_ONLY, vel=(3.0, 0.0, 0.0))
    world.run(2.0)
    assert world.vehicle.truth.vn_m_s > 2.9
    gcs.setpoint(POSITION_ONLY, pos=(50.0, 0.0, -10.0), frame=mavlink.MAV_FRAME_GLOBAL)
    world.run(0.9)  # the velocity target alone would still be flying at 3 m/s here
    assert abs(world.vehicle.truth.vn_m_s) < 2.0  # braking (at least 1.5 m/s^2)
    world.run(3.0)
    assert abs(world.vehicle.truth.vn_m_s) < 0.1
    assert world.vehicle.truth.north_m < 9.0


def test_mask_ignoring_everything_is_rejected() -> None:
    world, gcs = _flying()
    gcs.setpoint(POSITION_ONLY, pos=(10.0, 0.0, -10.0))
    world.run(1.0)
    gcs.setpoint(0b110111111111, pos=(-30.0, 0.0, -10.0))  # pos, vel, acc all ignored
    world.run(10.0)
    assert abs(world.vehicle.truth.north_m - 10.0) < 0.05


def test_offset_and_body_frames() -> None:
    world, gcs = _flying()
    gcs.setpoint(WITH_YAW, pos=(0.0, 0.0, -10.0), yaw=math.pi / 2)  # face east
    world.run(5.0)
    assert abs(world.vehicle.truth.yaw_rad - math.pi / 2) < 0.01
    gcs.setpoint(WITH_YAW, pos=(5.0, 0.0, 0.0), frame=mavlink.MAV_FRAME_BODY_OFFSET_NED,
                 yaw=0.0)  # body frame: yaw relative, 0 = keep facing east
    world.run(8.0)
    t = world.vehicle.truth
    assert math.dist((t.north_m, t.east_m, t.down_m), (0.0, 5.0, -10.0)) < 0.05  # forward=east
    gcs.setpoint(WITH_YAW, pos=(3.0, 0.0, -2.0), frame=mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                 yaw=math.pi / 2)
    world.run(8.0)
    t = world.vehicle.truth
    assert math.dist((t.north_m, t.east_m, t.down_m), (3.0, 5.0, -12.0)) < 0.05


def test_yaw_target_turns_at_limited_rate() -> None:
    world, gcs = _flying()
    start = world.now
    gcs.setpoint(WITH_YAW, pos=(0.0, 0.0, -10.0), yaw=math.pi)
    world.run(4.0)
    tr = _track(world, start)
    rates = np.diff(np.unwrap(tr[:, 7])) / np.diff(tr[:, 0])
    assert np.abs(rates).max() <= math.radians(90) * 1.01
    assert abs(abs(world.vehicle.truth.yaw_rad) - math.pi) < 0.01
    # 180 degrees at 90 deg/s takes at least 2 s
    first = tr[np.argmax(np.abs(np.abs(tr[:, 7]) - math.pi) < 0.02), 0] - start
    assert 2.0 <= first < 3.5


def test_yaw_rate_target_times_out() -> None:
    world, gcs = _flying()
    gcs.setpoint(WITH_YAW_RATE, pos=(0.0, 0.0, -10.0), yaw_rate=0.5)
    world.run(2.0)
    assert abs(world.vehicle.autopilot.airframe.yaw_rate_rad_s - 0.5) < 1e-6
    world.run(2.0)
    assert world.vehicle.autopilot.airframe.yaw_rate_rad_s == 0.0


def test_yaw_follows_travel_when_yaw_ignored() -> None:
    world, gcs = _flying()
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 30.0, -10.0))  # east, mask ignores yaw
    world.run(4.0)
    assert abs(world.vehicle.truth.yaw_rad - math.pi / 2) < 0.02
