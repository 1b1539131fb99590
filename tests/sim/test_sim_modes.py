"""LAND, RTL, LOITER/BRAKE, STABILIZE behaviour."""

from __future__ import annotations

import math

from sim_testing import POSITION_ONLY, VELOCITY_ONLY, World

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED


def _flying(alt_m: float = 10.0, **options):
    world = World(ekf_ready_s=0.5, **options)
    gcs = world.link()
    world.flying_guided(gcs, alt_m)
    return world, gcs


def test_land_descends_at_land_speed_and_disarms_at_touchdown() -> None:
    world, gcs = _flying(alt_m=8.0)
    gcs.setpoint(POSITION_ONLY, pos=(6.0, -4.0, -8.0))
    world.run(10.0)
    assert gcs.set_mode(CopterMode.LAND) == ACCEPTED
    start = world.now
    assert world.run_until(lambda: world.vehicle.truth.landed, 30.0)
    touchdown = world.now
    assert world.run_until(lambda: not world.vehicle.truth.armed, 1.0)
    assert world.now - touchdown <= 0.02  # at touchdown, not after DISARM_DELAY
    t = world.vehicle.truth
    assert t.landed and t.down_m == 0.0
    assert math.dist((t.north_m, t.east_m), (6.0, -4.0)) < 0.05
    descent = [s for s in world.vehicle.track if s.t_s > start + 3.0 and not s.landed]
    assert all(abs(s.vd_m_s - 0.7) < 0.02 for s in descent)  # land_speed_m_s
    assert 8.0 / 0.7 < touchdown - start < 8.0 / 0.7 + 2.0
    assert "Land complete" in gcs.texts()
    world.run(1.0)
    states = [m.landed_state for m in gcs.received("EXTENDED_SYS_STATE", since=start)]
    assert mavlink.MAV_LANDED_STATE_LANDING in states
    assert states[-1] == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_land_command_switches_to_land() -> None:
    world, gcs = _flying(alt_m=3.0)
    assert gcs.command(mavlink.MAV_CMD_NAV_LAND) == ACCEPTED
    assert world.vehicle.truth.mode == CopterMode.LAND
    assert world.run_until(lambda: not world.vehicle.truth.armed, 15.0)


def test_rtl_climbs_returns_home_and_lands() -> None:
    world, gcs = _flying(alt_m=5.0, rtl_alt_m=15.0)
    gcs.setpoint(POSITION_ONLY, pos=(30.0, 40.0, -5.0))
    world.run(16.0)
    assert gcs.set_mode(CopterMode.RTL) == ACCEPTED
    start = world.now
    assert world.run_until(lambda: not world.vehicle.truth.armed, 90.0)
    t = world.vehicle.truth
    assert math.hypot(t.north_m, t.east_m) < 0.1 and t.landed
    leg = [s for s in world.vehicle.track if s.t_s > start]
    assert min(s.down_m for s in leg) < -14.9  # climbed to rtl_alt_m ...
    assert min(s.down_m for s in leg) > -15.1
    # ... before moving: no horizontal progress while still below 14 m
    low = [s for s in leg if s.down_m > -14.0 and s.t_s < start + 8.0]
    assert all(math.dist((s.north_m, s.east_m), (30.0, 40.0)) < 0.2 for s in low)
    # straight line home: distance from the line through (30,40) and home stays small
    cross = [abs(s.north_m * 40.0 - s.east_m * 30.0) / 50.0 for s in leg]
    assert max(cross) < 0.1


def test_rtl_above_rtl_alt_keeps_altitude() -> None:
    world, gcs = _flying(alt_m=20.0, rtl_alt_m=15.0)
    gcs.setpoint(POSITION_ONLY, pos=(40.0, 0.0, -20.0))
    world.run(14.0)
    gcs.set_mode(CopterMode.RTL)
    start = world.now
    assert world.run_until(lambda: abs(world.vehicle.truth.north_m) < 0.5, 20.0)
    leg = [s for s in world.vehicle.track if s.t_s > start]
    assert all(abs(s.down_m + 20.0) < 0.1 for s in leg)  # no climb, no descent on the way


def test_loiter_and_brake_hold_position() -> None:
    for mode in (CopterMode.LOITER, CopterMode.BRAKE):
        world, gcs = _flying()
        for _ in range(30):
            gcs.setpoint(VELOCITY_ONLY, vel=(4.0, 0.0, 0.0))
            world.run(0.1)
        assert gcs.set_mode(mode) == ACCEPTED
        world.run(6.0)
        held = world.vehicle.truth
        world.run(20.0)
        t = world.vehicle.truth
        assert abs(t.vn_m_s) < 0.01
        assert math.dist((held.north_m, held.down_m), (t.north_m, t.down_m)) < 0.05


def test_stabilize_in_flight_drifts_with_the_wind_but_keeps_altitude() -> None:
    world, gcs = _flying(wind_speed_m_s=4.0, wind_from_deg=270.0)  # from the west
    gcs.set_mode(CopterMode.STABILIZE)
    start = world.vehicle.truth
    world.run(10.0)
    t = world.vehicle.truth
    assert t.east_m - start.east_m > 5.0  # blown east
    assert abs(t.down_m + 10.0) < 0.2


def test_land_on_the_ground_disarms_at_once() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    gcs.set_mode(CopterMode.GUIDED)
    gcs.arm()
    gcs.set_mode(CopterMode.LAND)
    world.run(0.1)
    assert not world.vehicle.truth.armed
