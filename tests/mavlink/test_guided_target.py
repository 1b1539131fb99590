"""The autopilot's POSITION_TARGET_GLOBAL_INT becomes a GuidedTarget event (AMSL), as
ArduPilot Copter sends it; a GCS's or a target without a position is no event."""

from __future__ import annotations

import math

import pytest
import shipped_settings

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.session import CompanionSession, GuidedTarget


def _linked() -> tuple[CompanionSession, Codec]:
    session = CompanionSession(shipped_settings.session(), now=0.0)
    ap = Codec(1, 1)
    session.receive(ap.encode(ap.mav.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, mavlink.MAV_STATE_ACTIVE)), 0.0)
    session.pop_events()
    return session, ap


def _target(codec: Codec, frame=mavlink.MAV_FRAME_GLOBAL, mask=0xFFF8, alt=252.5) -> bytes:
    return codec.encode(codec.mav.position_target_global_int_encode(
        1000, frame, mask, 450628000, 76590000, alt, 0, 0, 0, 0, 0, 0, 0, 0))


def test_the_autopilots_target_is_an_event_in_amsl() -> None:
    session, ap = _linked()
    session.receive(_target(ap), 1.0)
    (event,) = [e for e in session.pop_events() if isinstance(e, GuidedTarget)]
    assert event.point.lat_deg == pytest.approx(45.0628)
    assert event.point.lon_deg == pytest.approx(7.659)
    assert event.point.alt_m == pytest.approx(252.5)


def test_no_event_without_a_position_or_from_a_ground_station() -> None:
    session, ap = _linked()
    session.receive(_target(ap, mask=0xFFFF), 1.0)  # position ignored
    session.receive(_target(ap, alt=math.nan), 1.0)
    session.receive(_target(ap, frame=mavlink.MAV_FRAME_LOCAL_NED), 1.0)
    session.receive(_target(Codec(255, 190)), 1.0)  # a GCS is not the autopilot
    session.receive(_target(ap, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), 1.0)  # no home
    assert not [e for e in session.pop_events() if isinstance(e, GuidedTarget)]


def test_the_target_is_requested_as_a_stream() -> None:
    session, ap = _linked()
    asked = set()
    for step in range(40):  # one SET_MESSAGE_INTERVAL in flight at a time: ACK each
        for msg in Codec(1, 1).decode(session.poll(step * 0.01)):
            if msg.get_type() == "COMMAND_LONG" and \
                    msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                asked.add(int(msg.param1))
                session.receive(ap.encode(ap.mav.command_ack_encode(
                    msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 196)), step * 0.01)
    assert mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT in asked


def _home(session: CompanionSession, ap: Codec) -> None:
    session.receive(ap.encode(ap.mav.home_position_encode(
        450628000, 76590000, 240000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)), 0.5)


def test_a_gcs_goal_heard_behind_a_router_is_an_event() -> None:
    """MAVProxy's `guided` (MISSION_ITEM_INT current=2), QGC's DO_REPOSITION (COMMAND_INT,
    and COMMAND_LONG) and a SET_POSITION_TARGET_GLOBAL_INT, from GCS 255 to the autopilot."""
    session, ap = _linked()
    _home(session, ap)
    gcs = Codec(255, 190)
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    session.receive(gcs.encode(gcs.mav.mission_item_int_encode(
        1, 1, 0, rel, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0, 0, 0, 0, 0, 450629000, 76590000,
        10.0)), 1.0)
    session.receive(gcs.encode(gcs.mav.command_int_encode(
        1, 1, rel, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, math.nan, 450630000,
        76590000, 12.0)), 1.0)
    session.receive(gcs.encode(gcs.mav.set_position_target_global_int_encode(
        0, 1, 1, mavlink.MAV_FRAME_GLOBAL_INT, 0xFF8, 450631000, 76590000, 260.0,
        0, 0, 0, 0, 0, 0, 0, 0)), 1.0)
    session.receive(gcs.encode(gcs.mav.command_long_encode(  # taken as COMMAND_INT, relative
        1, 1, mavlink.MAV_CMD_DO_REPOSITION, 0, -1, 0, 0, math.nan, 45.0632, 7.659, 5.0)), 1.0)
    points = [e.point for e in session.pop_events() if isinstance(e, GuidedTarget)]
    assert [round(p.lat_deg, 4) for p in points] == [45.0629, 45.063, 45.0631, 45.0632]
    assert [p.alt_m for p in points] == pytest.approx([250.0, 252.0, 260.0, 245.0])


def test_a_mission_upload_or_another_vehicles_goal_is_no_goal() -> None:
    session, ap = _linked()
    _home(session, ap)
    gcs = Codec(255, 190)
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    for current, target in ((0, 1), (1, 1), (2, 9)):  # mission items; another system's goal
        session.receive(gcs.encode(gcs.mav.mission_item_int_encode(
            target, 1, 0, rel, mavlink.MAV_CMD_NAV_WAYPOINT, current, 0, 0, 0, 0, 0,
            450629000, 76590000, 10.0)), 1.0)
    assert not [e for e in session.pop_events() if isinstance(e, GuidedTarget)]
