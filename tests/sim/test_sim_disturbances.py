"""GPS noise on the reported position and wind: what they do to the truth and the reports."""

from __future__ import annotations

import math

import numpy as np
from sim_testing import POSITION_ONLY, World

from avoidd.geo import geo_to_ned
from avoidd.sim.options import SimOptions, SimOptionsError


def _hover(world: World, gcs, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Reported LOCAL_POSITION_NED and true positions while holding (0, 0, -10)."""
    start = world.now
    world.run(seconds)
    reported = np.array([(m.x, m.y, m.z) for m in gcs.received("LOCAL_POSITION_NED", start)])
    truth = np.array([(s.north_m, s.east_m, s.down_m) for s in world.vehicle.track
                      if s.t_s >= start])
    return reported, truth


def test_position_noise_on_reports_and_wobble_on_the_truth() -> None:
    world = World(ekf_ready_s=0.5, position_noise_m=0.5, seed=3)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    reported, truth = _hover(world, gcs, 60.0)
    truth_at_reports = truth[: len(reported)]
    noise = reported[: len(truth_at_reports)] - truth_at_reports
    assert math.isclose(float(noise[:, 0].std()), 0.5, rel_tol=0.15)
    assert math.isclose(float(noise[:, 1].std()), 0.5, rel_tol=0.15)
    wobble_rms = float(np.sqrt(np.mean(truth[:, 0] ** 2 + truth[:, 1] ** 2)))
    assert 0.1 < wobble_rms < 0.6  # real wobble, smaller than the noise itself
    assert np.hypot(truth[:, 0], truth[:, 1]).max() < 1.5
    # GLOBAL_POSITION_INT is the same noisy estimate, in degrees
    g = gcs.received("GLOBAL_POSITION_INT")[-1]
    lp = gcs.received("LOCAL_POSITION_NED")[-1]
    n, e, _ = geo_to_ned(SimOptions().home, _geo(g))
    assert abs(n - lp.x) < 0.05 and abs(e - lp.y) < 0.05
    assert abs(g.relative_alt / 1000 + lp.z) < 0.01


def _geo(g):
    from avoidd.geo import GeoPoint

    return GeoPoint(g.lat / 1e7, g.lon / 1e7, g.alt / 1000)


def test_noise_is_seeded() -> None:
    runs = []
    for _ in range(2):
        world = World(ekf_ready_s=0.5, position_noise_m=1.0, seed=11)
        gcs = world.link()
        world.run(3.0)
        runs.append([m.x for m in gcs.received("LOCAL_POSITION_NED")])
    assert runs[0] == runs[1] and len(set(runs[0])) > 10


def test_no_noise_reports_the_truth() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    gcs.setpoint(POSITION_ONLY, pos=(20.0, 5.0, -12.0))
    compared = 0
    for _ in range(500):
        seen = len(gcs.received("LOCAL_POSITION_NED"))
        world.step()
        if len(gcs.received("LOCAL_POSITION_NED")) > seen:
            m, t = gcs.received("LOCAL_POSITION_NED")[-1], world.vehicle.truth
            assert math.dist((m.x, m.y, m.z), (t.north_m, t.east_m, t.down_m)) < 1e-4
            assert math.dist((m.vx, m.vy, m.vz), (t.vn_m_s, t.ve_m_s, t.vd_m_s)) < 1e-4
            compared += 1
    assert compared == 50


def test_wind_with_gusts_is_fought_with_bounded_error() -> None:
    world = World(ekf_ready_s=0.5, wind_speed_m_s=6.0, wind_from_deg=45.0, gust_m_s=2.0,
                  seed=5)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    world.run(10.0)
    _, truth = _hover(world, gcs, 60.0)
    error = np.hypot(truth[:, 0], truth[:, 1])
    assert error.max() > 0.1  # noticeable ...
    assert error.max() < 2.0  # ... but bounded
    assert np.abs(truth[:, 2] + 10).max() < 0.1  # gusts are horizontal
    roll_pitch = [(m.roll, m.pitch) for m in gcs.received("ATTITUDE")[-100:]]
    # leaning into a wind from the north-east: nose down (pitch < 0) and rolled right
    assert np.mean([p for _, p in roll_pitch]) < -0.05
    assert np.mean([r for r, _ in roll_pitch]) > 0.05


def test_steady_wind_without_gusts_leaves_no_steady_error() -> None:
    world = World(ekf_ready_s=0.5, wind_speed_m_s=8.0, wind_from_deg=180.0)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    world.run(30.0)
    t = world.vehicle.truth
    assert math.hypot(t.north_m, t.east_m) < 0.05  # the integrator takes the wind out


def test_options_are_validated_naming_the_field() -> None:
    for field, value in (("position_noise_m", -1.0), ("max_speed_xy_m_s", 0.0),
                         ("physics_rate_hz", float("nan"))):
        try:
            SimOptions(**{field: value})
        except SimOptionsError as err:
            assert err.field == field and field in str(err)
        else:
            raise AssertionError(f"{field}={value} accepted")


def test_a_gps_jump_moves_the_estimate_and_not_the_vehicle() -> None:
    """As ArduPilot's position controller on an EKF reset: its targets move with the jump,
    so a vehicle holding a position target is not flown 2 m to undo it."""
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    world.run(3.0)
    world.vehicle.autopilot.estimator.glitch_ned = np.array([0.0, 2.0, 0.0])
    reported, truth = _hover(world, gcs, 5.0)
    assert np.abs(truth[:, :2]).max() < 0.05  # the vehicle stayed put
    assert abs(reported[-1][1] - 2.0) < 0.05  # the estimate jumped
    # Streaming the old frame's target again is what moves it: 2 m the other way.
    gcs.setpoint(POSITION_ONLY, pos=(0.0, 0.0, -10.0))
    world.run(8.0)
    truth = world.vehicle.track[-1]
    assert abs(truth.east_m + 2.0) < 0.1, truth
