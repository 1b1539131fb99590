"""Telemetry streams, message intervals, one-shot requests, TIMESYNC."""

from __future__ import annotations

import math

from sim_testing import World

from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.sim.options import SimOptions

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
M = mavlink


def _rate_hz(link, kind: str, since: float, until: float) -> float:
    times = [t for t in link.times(kind) if since <= t < until]
    return len(times) / (until - since)


def test_default_rates() -> None:
    world = World(ekf_ready_s=1.0)
    gcs = world.link()
    world.run(21.5)
    expected = {"HEARTBEAT": 1, "LOCAL_POSITION_NED": 10, "ATTITUDE": 10,
                "GLOBAL_POSITION_INT": 10, "EXTENDED_SYS_STATE": 2, "SYS_STATUS": 1,
                "MISSION_CURRENT": 1, "HOME_POSITION": 0.5, "GPS_GLOBAL_ORIGIN": 0.2}
    for kind, hz in expected.items():
        # from 1.5 s: the EKF-ready event at 1.0 s also sends HOME_POSITION and the origin
        assert math.isclose(_rate_hz(gcs, kind, 1.5, 21.5), hz, rel_tol=0.06), kind


def test_position_and_origin_only_once_ekf_is_ready() -> None:
    world = World(ekf_ready_s=3.0)
    gcs = world.link()
    world.run(2.9)
    assert gcs.received("LOCAL_POSITION_NED") == []
    assert gcs.received("GPS_GLOBAL_ORIGIN") == [] and gcs.received("HOME_POSITION") == []
    assert gcs.received("GLOBAL_POSITION_INT")  # ArduPilot sends it regardless
    world.run(0.2)
    origin = gcs.wait_for("GPS_GLOBAL_ORIGIN")
    assert origin.latitude == round(45.0628 * 1e7) and origin.altitude == 240000
    assert "EKF3 IMU0 origin set" in gcs.texts()


def test_time_boot_ms_is_sim_time() -> None:
    world = World()
    gcs = world.link()
    world.run(7.0)
    t, msg = next((t, m) for t, m in reversed(gcs.inbox) if m.get_type() == "ATTITUDE")
    assert abs(msg.time_boot_ms - t * 1000) <= 10


def test_set_message_interval_changes_the_measured_rate_on_that_link_only() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    other = world.link(system=1, component=191)
    world.run(1.0)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE,
                       20_000) == ACCEPTED  # 50 Hz
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       -1) == ACCEPTED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT,
                       500_000) == ACCEPTED
    start = world.now
    world.run(5.0)
    assert math.isclose(_rate_hz(gcs, "ATTITUDE", start, world.now), 50, rel_tol=0.05)
    assert _rate_hz(gcs, "LOCAL_POSITION_NED", start + 0.01, world.now) == 0
    assert math.isclose(_rate_hz(gcs, "HEARTBEAT", start, world.now), 2, rel_tol=0.1)
    assert math.isclose(_rate_hz(other, "ATTITUDE", start, world.now), 10, rel_tol=0.05)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE,
                       1_000) == ACCEPTED  # 1000 Hz asked: capped at 50 Hz
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       0) == ACCEPTED  # back to default
    start = world.now
    world.run(4.0)
    assert math.isclose(_rate_hz(gcs, "ATTITUDE", start, world.now), 50, rel_tol=0.05)
    assert math.isclose(_rate_hz(gcs, "LOCAL_POSITION_NED", start, world.now), 10,
                        rel_tol=0.05)


def test_interval_for_unknown_message_fails_and_get_interval_reports() -> None:
    world = World()
    gcs = world.link()
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100_000) == M.MAV_RESULT_FAILED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME,
                       250_000) == ACCEPTED  # streamable though off by default
    assert gcs.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME) == ACCEPTED
    reply = gcs.received("MESSAGE_INTERVAL")[-1]  # sent right after the ack
    assert (reply.message_id, reply.interval_us) == (M.MAVLINK_MSG_ID_SYSTEM_TIME, 250_000)
    start = world.now
    world.run(2.0)
    assert math.isclose(_rate_hz(gcs, "SYSTEM_TIME", start, world.now), 4, rel_tol=0.15)


def test_request_message_one_shot_after_its_ack() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    start = len(gcs.inbox)
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACCEPTED
    kinds = [m.get_type() for _, m in gcs.inbox[start:]]
    assert kinds.index("COMMAND_ACK") < kinds.index("AUTOPILOT_VERSION")
    version = gcs.received("AUTOPILOT_VERSION")[0]
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    world.run(3.0)
    assert len(gcs.received("AUTOPILOT_VERSION")) == 1
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 54321) == M.MAV_RESULT_FAILED
    assert gcs.command(M.MAV_CMD_GET_HOME_POSITION) == ACCEPTED


def test_timesync_reply() -> None:
    world = World()
    gcs = world.link()
    world.run(2.5)
    gcs.send(gcs.mav.timesync_encode(0, 123456789))
    reply = gcs.wait_for("TIMESYNC")
    assert reply.ts1 == 123456789
    assert reply.tc1 == round(2.5e9)  # sim time since boot, ns
    gcs.send(gcs.mav.timesync_encode(5, 42))  # a reply, not a request: no answer
    world.run(0.5)
    assert len(gcs.received("TIMESYNC")) == 1


def test_sim_state_is_the_true_state_and_streams_only_when_asked() -> None:
    """SIM_STATE is SITL's physics, the truth bench/sitl.py judges by: here too it is the
    airframe's state, not the noisy estimate LOCAL_POSITION_NED reports."""
    world = World(ekf_ready_s=0.5, position_noise_m=2.0)
    gcs = world.link()
    world.flying_guided(gcs, alt_m=5.0)
    assert gcs.received("SIM_STATE") == []  # SITL streams nothing unasked
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SIM_STATE,
                       20_000) == ACCEPTED
    asked = world.now
    world.run(2.0)
    assert math.isclose(_rate_hz(gcs, "SIM_STATE", asked + 0.1, asked + 2.0), 50, rel_tol=0.06)
    msg = gcs.received("SIM_STATE")[-1]
    truth = world.vehicle.truth
    here = ned_to_geo(SimOptions().home, truth.north_m, truth.east_m, truth.down_m)
    assert (msg.lat_int, msg.lon_int) == (round(here.lat_deg * 1e7), round(here.lon_deg * 1e7))
    assert math.isclose(msg.lat, here.lat_deg, abs_tol=1e-5)  # a float32 of degrees
    assert math.isclose(msg.alt, here.alt_m, abs_tol=0.05)
    assert math.isclose(msg.yaw, truth.yaw_rad, abs_tol=1e-3)
    w, x, y, z = msg.q1, msg.q2, msg.q3, msg.q4
    assert math.isclose(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)), msg.yaw,
                        abs_tol=1e-6)
    estimate = gcs.received("LOCAL_POSITION_NED")[-1]
    assert math.dist((estimate.x, estimate.y), (truth.north_m, truth.east_m)) > 0.05


def test_streams_on_request_send_only_the_heartbeat_until_asked() -> None:
    """As SITL with every stream rate 0 (the sim-vs-SITL rates probe): HEARTBEAT alone
    unasked, a message once asked for, and interval 0 ("default") turns it off again."""
    world = World(ekf_ready_s=1.0, streams_on_request=True)
    gcs = world.link()
    world.run(5.0)
    streamed = {m.get_type() for _, m in gcs.inbox} - {"STATUSTEXT", "HOME_POSITION",
                                                          "GPS_GLOBAL_ORIGIN"}
    assert streamed == {"HEARTBEAT"}  # the EKF-ready event's one-shot messages aside
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       50_000) == ACCEPTED
    world.run(2.0)
    assert abs(_rate_hz(gcs, "LOCAL_POSITION_NED", world.now - 2.0, world.now) - 20) <= 1
    assert gcs.received("ATTITUDE") == []
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       0) == ACCEPTED
    since = world.now + 0.1
    world.run(2.0)
    assert gcs.times("LOCAL_POSITION_NED", since) == []
