"""The companion session against a scripted autopilot, in memory with a simulated clock."""

from __future__ import annotations

import random

import pytest
import shipped_settings

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.session import (
    PARAMS_CHECKED,
    CompanionSession,
    LinkLost,
    LinkUp,
    ParamValue,
)
from avoidd.mavlink.setpoints import MASK_POSITION_VELOCITY_YAW, Setpoint


def _heartbeat(codec: Codec, mode: int = 4, armed: bool = False, kind=mavlink.MAV_TYPE_QUADROTOR,
               autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) -> bytes:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return codec.encode(codec.mav.heartbeat_encode(kind, autopilot, base, mode,
                                                   mavlink.MAV_STATE_ACTIVE))


def _sent(session: CompanionSession, now: float) -> list:
    return Codec(1, 1).decode(session.poll(now))


def test_heartbeat_identity_and_health():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    session.system_status = mavlink.MAV_STATE_STANDBY
    hb = [m for m in _sent(session, 0.0) if m.get_type() == "HEARTBEAT"]
    assert len(hb) == 1
    assert hb[0].type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert hb[0].autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert hb[0].get_srcComponent() == mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE
    assert hb[0].system_status == mavlink.MAV_STATE_STANDBY
    assert not [m for m in _sent(session, 0.5) if m.get_type() == "HEARTBEAT"]
    assert [m for m in _sent(session, 1.0) if m.get_type() == "HEARTBEAT"]


def test_finds_the_autopilot_ignoring_gcs_and_other_companions():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    gcs, camera, ap = Codec(255, 190), Codec(1, 100), Codec(7, 1)
    session.receive(_heartbeat(gcs, kind=mavlink.MAV_TYPE_GCS,
                               autopilot=mavlink.MAV_AUTOPILOT_INVALID), 0.1)
    session.receive(_heartbeat(camera, kind=mavlink.MAV_TYPE_CAMERA), 0.1)
    assert session.autopilot is None and not session.link_up
    session.receive(_heartbeat(ap, mode=5, armed=True), 0.2)
    assert session.autopilot == (7, 1)
    assert session.codec.system_id == 7  # we take the vehicle's system id
    assert session.pop_events() == [LinkUp(7, 1)]
    assert session.state.mode == 5 and session.state.armed
    # Another vehicle's telemetry does not leak into our state.
    other = Codec(8, 1)
    session.receive(other.encode(other.mav.local_position_ned_encode(1, 9, 9, 9, 0, 0, 0)), 0.3)
    assert session.state.position is None


def test_stream_rates_requested_on_link_up():
    session = CompanionSession(shipped_settings.session(pose_rate_hz=50.0), now=0.0)
    session.receive(_heartbeat(Codec(1, 1)), 0.0)
    requested = {}
    t = 0.0
    for _ in range(40):  # one SET_MESSAGE_INTERVAL in flight at a time; ACK each
        for msg in _sent(session, t):
            if msg.get_type() == "COMMAND_LONG" and \
                    msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                requested[int(msg.param1)] = msg.param2
                ap = Codec(1, 1)
                ack = ap.mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_ACCEPTED,
                                                0, 0, 1, 196)
                session.receive(ap.encode(ack), t)
        t += 0.01
    assert requested[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == 20000  # 50 Hz in us
    assert requested[mavlink.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(1e6 / 30)
    assert requested[mavlink.MAVLINK_MSG_ID_HEARTBEAT] == 1e5  # mode changes seen in 0.1 s
    assert mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN in requested


def test_link_lost_and_regained():
    session = CompanionSession(shipped_settings.session(heartbeat_timeout_s=2.0), now=0.0)
    ap = Codec(1, 1)
    session.receive(_heartbeat(ap), 0.0)
    session.poll(1.9)
    assert session.link_up
    session.poll(2.1)
    assert not session.link_up
    events = session.pop_events()
    assert isinstance(events[-1], LinkLost) and events[-1].silent_s > 2.0
    session.receive(_heartbeat(ap), 5.0)
    assert session.link_up and session.pop_events() == [LinkUp(1, 1)]


def test_garbage_is_counted_not_raised():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    ap = Codec(1, 1)
    session.receive(random.Random(1).randbytes(5000), 0.0)
    for _ in range(20):  # a false start byte can swallow up to ~280 bytes after garbage
        session.receive(_heartbeat(ap), 0.1)
    assert session.link_up
    assert session.codec.bad_frames > 0


def test_setpoint_and_statustext_encoding():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    session.receive(_heartbeat(Codec(1, 1)), 0.0)
    session.poll(0.0)
    session.send_setpoint(Setpoint((1.0, 2.0, -3.0), (0.5, 0.0, 0.0), 1.57), 0.25)
    session.statustext("x" * 70)
    msgs = _sent(session, 0.26)
    sp = next(m for m in msgs if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED")
    assert (sp.target_system, sp.target_component) == (1, 1)
    assert sp.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert sp.type_mask == MASK_POSITION_VELOCITY_YAW == 2496
    assert (sp.x, sp.y, sp.z, sp.vx) == (1.0, 2.0, -3.0, 0.5)
    assert sp.time_boot_ms == 250
    texts = [m for m in msgs if m.get_type() == "STATUSTEXT"]
    assert len(texts) == 2 and texts[0].id == texts[1].id != 0
    assert [t.chunk_seq for t in texts] == [0, 1]
    assert (texts[0].text + texts[1].text) == "avoidd: " + "x" * 70


def test_autopilot_timesync_request_is_answered():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    ap = Codec(1, 1)
    session.receive(_heartbeat(ap), 0.0)
    session.poll(0.0)
    session.receive(ap.encode(ap.mav.timesync_encode(0, 123456789)), 3.0)
    reply = [m for m in _sent(session, 3.0) if m.get_type() == "TIMESYNC" and m.tc1 != 0]
    assert reply and reply[0].ts1 == 123456789 and reply[0].tc1 == int(3.0 * 1e9)


def _param_requests(session: CompanionSession, now: float) -> list[str]:
    return [m.param_id for m in _sent(session, now) if m.get_type() == "PARAM_REQUEST_READ"]


def test_guid_timeout_is_asked_for_retried_and_reported():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    ap = Codec(1, 1)
    assert _param_requests(session, 0.0) == []  # no link yet: nobody to ask
    session.receive(_heartbeat(ap), 0.0)
    session.pop_events()
    assert _param_requests(session, 0.0) == list(PARAMS_CHECKED)  # GUID_TIMEOUT, FENCE_*
    assert _param_requests(session, 1.0) == []
    session.receive(_heartbeat(ap), 1.5)
    assert _param_requests(session, 2.0) == list(PARAMS_CHECKED)  # unanswered: asked again
    other = ap.mav.param_value_encode(b"WPNAV_SPEED", 500.0, mavlink.MAV_PARAM_TYPE_REAL32,
                                      900, 3)
    session.receive(ap.encode(other), 2.1)
    answer = ap.mav.param_value_encode(b"GUID_TIMEOUT", 3.0, mavlink.MAV_PARAM_TYPE_REAL32,
                                       900, 4)
    session.receive(ap.encode(answer), 2.2)
    assert session.pop_events() == [ParamValue("GUID_TIMEOUT", 3.0)]
    assert session.params == {"GUID_TIMEOUT": 3.0}
    session.receive(_heartbeat(ap), 3.5)
    assert "GUID_TIMEOUT" not in _param_requests(session, 4.0)  # answered: not asked again


def test_an_autopilot_that_never_answers_is_asked_three_times():
    session = CompanionSession(shipped_settings.session(), now=0.0)
    ap = Codec(1, 1)
    asked = 0
    for k in range(20):
        session.receive(_heartbeat(ap), k * 0.5)
        asked += len(_param_requests(session, k * 0.5))
    assert asked == 3 * len(PARAMS_CHECKED)


def test_chunked_statustext_ids_differ_per_message_and_repeat_run_to_run():
    """A GCS joins chunks by id: two long messages must not share one, and the same flight
    must send the same bytes in every process (a salted hash() did not)."""

    def ids() -> list[int]:
        session = CompanionSession(shipped_settings.session(), now=0.0)
        session.receive(_heartbeat(Codec(1, 1)), 0.0)
        session.poll(0.0)
        for text in ("a" * 70, "b" * 70, "a" * 70):
            session.statustext(text)
        return [m.id for m in _sent(session, 0.1) if m.get_type() == "STATUSTEXT"]

    first = ids()
    assert len(first) == 6 and len({first[0], first[2], first[4]}) == 3 and 0 not in first
    assert first == ids()
