import math

import pytest
from mission_frame import FRAME, REL, item_at

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.steps import (
    ChangeSpeed,
    Land,
    ReturnToLaunch,
    Skip,
    Takeoff,
    Waypoint,
    to_step,
    to_steps,
)


def test_relative_altitude_is_above_home_not_origin():
    step = to_step(item_at(10.0, 5.0, 10.0, param1=2.0), FRAME)
    assert isinstance(step, Waypoint)
    assert step.position == pytest.approx((10.0, 5.0, -11.0), abs=0.02)
    assert step.hold_s == 2.0


def test_absolute_altitude_and_local_frame():
    step = to_step(item_at(2.0, 1.0, 250.0, frame=mavlink.MAV_FRAME_GLOBAL_INT), FRAME)
    assert isinstance(step, Waypoint) and not step.keep_horizontal
    assert step.position == pytest.approx((2.0, 1.0, -10.0), abs=0.02)
    local = MissionItem(1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT,
                        x=4, y=5, z=-6.0)
    assert to_step(local, FRAME) == Waypoint(1, (4.0, 5.0, -6.0), 0.0)


def test_zero_latlon_waypoint_keeps_position():
    item = MissionItem(1, REL, mavlink.MAV_CMD_NAV_WAYPOINT, x=0, y=0, z=8.0)
    step = to_step(item, FRAME)
    assert isinstance(step, Waypoint) and step.keep_horizontal
    assert step.position[2] == pytest.approx(-9.0)


def test_other_commands():
    takeoff = MissionItem(1, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=5.0)
    assert to_step(takeoff, FRAME) == Takeoff(1, 5.0)
    speed = MissionItem(2, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED,
                        param1=1, param2=4.5)
    assert to_step(speed, FRAME) == ChangeSpeed(2, 4.5)
    assert to_step(MissionItem(3, REL, mavlink.MAV_CMD_NAV_LAND), FRAME) == Land(3, None)
    rtl = MissionItem(4, REL, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert to_step(rtl, FRAME) == ReturnToLaunch(4)


@pytest.mark.parametrize("item, reason", [
    (MissionItem(1, REL, mavlink.MAV_CMD_DO_SET_SERVO), "DO_SET_SERVO unsupported"),
    (item_at(1, 1, 5, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT),
     "terrain altitude unsupported"),
    (item_at(1, 1, 0.2), "below 0.5 m above home"),
    (MissionItem(1, REL, mavlink.MAV_CMD_NAV_WAYPOINT, x=950000000, y=10, z=5),
     "latitude/longitude out of range"),
    (MissionItem(1, REL, mavlink.MAV_CMD_NAV_WAYPOINT, x=1, y=1, z=math.nan), "non-finite"),
    (MissionItem(1, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=-3), "not above home"),
])
def test_unflyable_items_are_skipped_with_a_reason(item, reason):
    step = to_step(item, FRAME)
    assert isinstance(step, Skip) and reason in step.reason


def test_item_zero_is_home_and_not_a_step():
    items = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT),
             MissionItem(1, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=5.0)]
    assert to_steps(items, FRAME) == [Takeoff(1, 5.0)]
