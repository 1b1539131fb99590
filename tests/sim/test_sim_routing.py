"""Routing between links as ArduPilot does it, acks to the sender only, and bad input."""

from __future__ import annotations

import random

from sim_testing import World

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode


def test_statustext_from_companion_reaches_the_gcs() -> None:
    world = World()
    gcs = world.link()
    companion = world.link(system=1, component=191)
    companion.send(companion.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING,
                                                   b"avoidd: obstacle ahead"))
    world.step()
    got = [m for m in gcs.received("STATUSTEXT") if m.get_srcComponent() == 191]
    assert [m.text for m in got] == ["avoidd: obstacle ahead"]
    assert got[0].get_srcSystem() == 1
    assert world.vehicle.statustexts_seen == [(0.0, 1, 191, "avoidd: obstacle ahead")]
    assert not [m for m in companion.received("STATUSTEXT") if m.get_srcComponent() == 191]


def test_gcs_messages_reach_the_companion_and_targeted_ones_do_not() -> None:
    world = World()
    gcs = world.link()
    companion = world.link(system=1, component=191)
    gcs.send(gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                      0, 0, 0))
    # addressed to the companion: forwarded, not executed by the autopilot
    gcs.send(gcs.mav.command_long_encode(1, 191, mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                         CopterMode.LOITER, 0, 0, 0, 0, 0))
    # addressed to the autopilot only: executed, not forwarded
    gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                         CopterMode.GUIDED, 0, 0, 0, 0, 0))
    world.step()
    assert [m.get_srcSystem() for m in companion.received("HEARTBEAT")
            if m.type == mavlink.MAV_TYPE_GCS] == [255]
    forwarded = companion.received("COMMAND_LONG")
    assert [(m.target_component, m.param2) for m in forwarded] == [(191, CopterMode.LOITER)]
    assert world.vehicle.truth.mode == CopterMode.GUIDED
    # the ack for the autopilot's command goes to the GCS only
    assert [a.result for a in gcs.received("COMMAND_ACK")] == [mavlink.MAV_RESULT_ACCEPTED]
    assert companion.received("COMMAND_ACK") == []
    ack = gcs.received("COMMAND_ACK")[0]
    assert (ack.target_system, ack.target_component) == (255, 190)


def test_broadcast_to_system_is_both_executed_and_forwarded() -> None:
    world = World()
    gcs = world.link()
    companion = world.link(system=1, component=191)
    gcs.send(gcs.mav.command_long_encode(1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                         CopterMode.BRAKE, 0, 0, 0, 0, 0))
    world.step()
    assert world.vehicle.truth.mode == CopterMode.BRAKE
    assert len(companion.received("COMMAND_LONG")) == 1


def test_messages_for_another_system_are_only_forwarded() -> None:
    world = World()
    gcs = world.link()
    other = world.link(system=2, component=1)
    gcs.send(gcs.mav.command_long_encode(2, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                         CopterMode.LAND, 0, 0, 0, 0, 0))
    world.step()
    assert world.vehicle.truth.mode == CopterMode.STABILIZE
    assert len(other.received("COMMAND_LONG")) == 1
    assert gcs.received("COMMAND_ACK") == []


def test_repeated_command_with_confirmation_is_acked_again() -> None:
    world = World()
    gcs = world.link()
    for confirmation in (0, 1, 2):
        gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, confirmation,
                                             1, CopterMode.LOITER, 0, 0, 0, 0, 0))
    world.step()
    assert [a.result for a in gcs.received("COMMAND_ACK")] == [0, 0, 0]


def test_command_int_handled_like_command_long() -> None:
    world = World()
    gcs = world.link()
    gcs.send(gcs.mav.command_int_encode(1, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 1,
                                        CopterMode.RTL, 0, 0, 0, 0, 0))
    ack = gcs.wait_for("COMMAND_ACK")
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_DO_SET_MODE,
                                         mavlink.MAV_RESULT_ACCEPTED)
    assert world.vehicle.truth.mode == CopterMode.RTL


def test_garbage_bytes_do_not_crash_and_do_not_desync() -> None:
    world = World()
    gcs = world.link()
    rng = random.Random(7)
    for _ in range(200):
        gcs.send_raw(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
        world.step()
    # The parser resynchronises: a command repeated as a GCS retries gets through (the first
    # may be swallowed by a half-parsed garbage header, as with any MAVLink parser) ...
    for _ in range(3):
        gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                             CopterMode.BRAKE, 0, 0, 0, 0, 0))
        world.step()
    assert world.vehicle.truth.mode == CopterMode.BRAKE
    # ... and a frame that arrives in two pieces is assembled.
    frame = gcs.codec.encode(gcs.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, CopterMode.LOITER, 0, 0, 0, 0, 0))
    gcs.send_raw(frame[:5])
    world.step()
    gcs.send_raw(frame[5:])
    world.step()
    assert world.vehicle.truth.mode == CopterMode.LOITER
    # nonsense values in well-formed messages are refused, not raised
    nan = float("nan")
    gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, nan, nan,
                                         0, 0, 0, 0, 0))
    gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 1e30,
                                         nan, 0, 0, 0, 0, 0))
    gcs.setpoint(3576, pos=(nan, 0.0, 0.0))
    world.run(0.5)
    results = [a.result for a in gcs.received("COMMAND_ACK")]
    assert results[-2:] == [mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_FAILED]
    assert world.vehicle.truth.mode == CopterMode.LOITER
    assert gcs.wait_for("HEARTBEAT")
