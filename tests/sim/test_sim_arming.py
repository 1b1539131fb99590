"""Arming, take-off, modes and disarming as ArduPilot Copter does them."""

from __future__ import annotations

from sim_testing import World

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
FAILED = mavlink.MAV_RESULT_FAILED


def test_arming_refused_before_ekf_ready_and_accepted_after() -> None:
    world = World(ekf_ready_s=5.0)
    gcs = world.link()
    world.run(1.0)
    assert gcs.set_mode(CopterMode.GUIDED) == ACCEPTED
    assert gcs.arm() == FAILED
    assert "PreArm: Need Position Estimate" in gcs.texts()
    assert not world.vehicle.truth.armed
    world.run(4.5)  # now 5.5 s > ekf_ready_s
    assert gcs.arm() == ACCEPTED
    assert world.vehicle.truth.armed
    hb = gcs.wait_for("HEARTBEAT")
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE


def test_heartbeat_reports_copter_mode_and_flags() -> None:
    world = World()
    gcs = world.link()
    hb = gcs.wait_for("HEARTBEAT")
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR,
                                       mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.custom_mode == CopterMode.STABILIZE
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & (mavlink.MAV_MODE_FLAG_SAFETY_ARMED
                               | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED)
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert gcs.set_mode(CopterMode.GUIDED) == ACCEPTED
    hb = gcs.wait_for("HEARTBEAT", match=lambda m: m.custom_mode == CopterMode.GUIDED)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED


def test_set_mode_message_is_acked_with_its_message_id() -> None:
    world = World()
    gcs = world.link()
    gcs.send(gcs.mav.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                     CopterMode.LOITER))
    ack = gcs.wait_for("COMMAND_ACK")
    assert (ack.command, ack.result) == (mavlink.MAVLINK_MSG_ID_SET_MODE, ACCEPTED)
    assert world.vehicle.truth.mode == CopterMode.LOITER
    assert gcs.set_mode(99) == FAILED
    assert world.vehicle.truth.mode == CopterMode.LOITER


def test_arming_refused_in_auto() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    assert gcs.set_mode(CopterMode.AUTO) == ACCEPTED  # allowed while disarmed
    assert gcs.arm() == FAILED
    assert "Arm: Mode not armable" in gcs.texts()


def test_takeoff_only_in_guided_armed_and_landed() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.run(1.0)
    assert gcs.arm() == ACCEPTED  # in STABILIZE
    assert gcs.takeoff(10) == FAILED
    assert gcs.set_mode(CopterMode.GUIDED) == ACCEPTED
    assert gcs.takeoff(10) == ACCEPTED
    world.run(2.0)
    assert gcs.takeoff(20) == FAILED  # already flying


def test_takeoff_reaches_altitude_and_holds() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, alt_m=12.0)
    world.run(10.0)
    last = [s for s in world.vehicle.track if s.t_s > world.now - 10.0]
    assert all(abs(s.down_m + 12.0) < 0.05 for s in last)
    assert max(-s.vd_m_s for s in world.vehicle.track) <= 2.5 + 0.05  # max_speed_up_m_s
    states = {m.landed_state for m in gcs.received("EXTENDED_SYS_STATE")}
    assert {mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_TAKEOFF,
            mavlink.MAV_LANDED_STATE_IN_AIR} <= states


def test_auto_disarm_after_delay_on_ground() -> None:
    world = World(ekf_ready_s=0.5, disarm_delay_s=10.0)
    gcs = world.link()
    world.run(1.0)
    assert gcs.set_mode(CopterMode.GUIDED) == ACCEPTED
    assert gcs.arm() == ACCEPTED
    armed_at = world.now
    assert world.run_until(lambda: not world.vehicle.truth.armed, 15.0)
    assert 9.9 <= world.now - armed_at <= 10.2


def test_disarm_refused_in_flight_unless_forced() -> None:
    world = World(ekf_ready_s=0.5)
    gcs = world.link()
    world.flying_guided(gcs, alt_m=5.0)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == FAILED
    assert world.vehicle.truth.armed
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == ACCEPTED
    assert world.run_until(lambda: world.vehicle.truth.landed, 5.0)  # it falls


def test_unknown_command_unsupported() -> None:
    world = World()
    gcs = world.link()
    assert gcs.command(mavlink.MAV_CMD_DO_FENCE_ENABLE, 1) == mavlink.MAV_RESULT_UNSUPPORTED
