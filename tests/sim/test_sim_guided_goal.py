"""GUIDED destinations from a GCS, as ArduPilot Copter takes them: a MISSION_ITEM_INT with
current=2 and a COMMAND_INT MAV_CMD_DO_REPOSITION set a position target flown straight, which
POSITION_TARGET_GLOBAL_INT reports; a position + velocity setpoint is not reported."""

from __future__ import annotations

import math

import pytest
from sim_testing import POS_VEL, POSITION_ONLY, World

from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode

TARGET_ID = mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT


def _flying():
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, 10.0)
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, TARGET_ID, 250000) == \
        mavlink.MAV_RESULT_ACCEPTED
    return world, gcs


def _geo(world, north, east):
    return ned_to_geo(world.vehicle.autopilot.origin, north, east, 0.0)


def _guided_item(gcs, world, north, east, alt_m):
    goal = _geo(world, north, east)
    gcs.send(gcs.mav.mission_item_int_encode(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0,
        0, 0, 0, 0, round(goal.lat_deg * 1e7), round(goal.lon_deg * 1e7), alt_m))
    return gcs.wait_for("MISSION_ACK").type


def _reposition(gcs, world, north, east, alt_m):
    goal = _geo(world, north, east)
    gcs.send(gcs.mav.command_int_encode(
        1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
        -1, 0, 0, math.nan, round(goal.lat_deg * 1e7), round(goal.lon_deg * 1e7), alt_m))
    return gcs.wait_for("COMMAND_ACK", match=lambda m: m.command ==
                        mavlink.MAV_CMD_DO_REPOSITION).result


def test_a_guided_waypoint_is_flown_straight_and_reported() -> None:
    world, gcs = _flying()
    assert _guided_item(gcs, world, 30.0, 0.0, 15.0) == mavlink.MAV_MISSION_ACCEPTED
    since = world.now
    world.run(1.0)
    target = gcs.received("POSITION_TARGET_GLOBAL_INT", since)[-1]
    home = world.vehicle.autopilot.home
    goal = _geo(world, 30.0, 0.0)
    assert target.coordinate_frame == mavlink.MAV_FRAME_GLOBAL
    assert target.lat_int == pytest.approx(goal.lat_deg * 1e7, abs=2)
    assert target.alt == pytest.approx(home.alt_m + 15.0, abs=0.01)
    assert world.run_until(lambda: abs(world.vehicle.truth.north_m - 30.0) < 0.2, 30.0)
    assert max(abs(s.east_m) for s in world.vehicle.track if s.t_s >= since) < 0.05
    assert world.vehicle.truth.down_m == pytest.approx(-15.0, abs=0.2)
    assert len(world.vehicle.mission) <= 1  # never stored: item 0 (home) at most


def test_a_reposition_in_guided_is_taken_and_outside_guided_denied() -> None:
    world, gcs = _flying()
    assert _reposition(gcs, world, 0.0, 20.0, 10.0) == mavlink.MAV_RESULT_ACCEPTED
    assert world.run_until(lambda: abs(world.vehicle.truth.east_m - 20.0) < 0.2, 30.0)
    goal = _geo(world, 0.0, 0.0)  # as COMMAND_LONG (float degrees), taken as COMMAND_INT
    assert gcs.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, goal.lat_deg,
                       goal.lon_deg, 12.0) == mavlink.MAV_RESULT_ACCEPTED
    assert world.run_until(lambda: abs(world.vehicle.truth.east_m) < 0.3 and
                           abs(world.vehicle.truth.down_m + 12.0) < 0.2, 30.0)
    assert gcs.set_mode(CopterMode.LOITER) == mavlink.MAV_RESULT_ACCEPTED
    assert _reposition(gcs, world, 0.0, 40.0, 10.0) == mavlink.MAV_RESULT_DENIED


def test_only_a_position_alone_is_reported() -> None:
    world, gcs = _flying()
    since = world.now
    world.run(1.0)
    assert gcs.received("POSITION_TARGET_GLOBAL_INT", since)  # the hold after the take-off
    gcs.setpoint(POS_VEL, pos=(5.0, 0.0, -10.0))
    world.run(0.5)
    since = world.now
    world.run(1.0)
    assert not gcs.received("POSITION_TARGET_GLOBAL_INT", since)
    gcs.setpoint(POSITION_ONLY, pos=(5.0, 0.0, -10.0))
    world.run(1.0)
    assert gcs.received("POSITION_TARGET_GLOBAL_INT", since)


def test_a_guided_waypoint_on_the_ground_is_an_error() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run_until(lambda: world.vehicle.autopilot.ekf_ready, 30.0)
    assert gcs.set_mode(CopterMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert _guided_item(gcs, world, 30.0, 0.0, 15.0) == mavlink.MAV_MISSION_ERROR
