"""GroundStation against a tiny in-memory fake vehicle, on a simulated clock with lossy links."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim.gcs import GroundStation

Drop = Callable[[MAVLinkMessage], bool]
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def _never(msg: MAVLinkMessage) -> bool:
    return False


def drop_first(kind: str, n: int = 1, seq: int | None = None) -> Drop:
    """A predicate dropping the first `n` messages of type `kind` (and item `seq` if given)."""
    left = [n]

    def drop(msg: MAVLinkMessage) -> bool:
        if msg.get_type() != kind or (seq is not None and msg.seq != seq) or left[0] == 0:
            return False
        left[0] -= 1
        return True

    return drop


class FakeVehicle:
    """Just enough of an ArduPilot vehicle: mission upload, COMMAND_LONG, telemetry.

    `rerequest` makes it re-send MISSION_REQUEST after 0.5 s of silence, as ArduPilot does;
    without it only the GCS's MISSION_COUNT resend can recover a lost item.
    """

    def __init__(self, rerequest: bool = True, request_int: bool = False,
                 drop_in: Drop = _never, drop_out: Drop = _never,
                 reject_with: int | None = None, silent: bool = False,
                 stream: bool = False) -> None:
        self.codec = Codec(1, 1)
        self.rerequest = rerequest
        self.request_int = request_int
        self.drop_in, self.drop_out = drop_in, drop_out
        self.reject_with = reject_with
        self.silent = silent
        self.stream = stream
        self.received: list[MAVLinkMessage] = []
        self.mission: list[MissionItem] = []
        self.counts_received = 0
        self._incoming: list[MissionItem] | None = None
        self._expected = 0
        self._total = 0
        self._request_at = 0.0
        self._out: list[bytes] = []
        self.mode = CopterMode.STABILIZE
        self.armed = False

    def receive(self, data: bytes, now: float) -> None:
        for msg in self.codec.decode(data):
            if self.drop_in(msg):
                continue
            self.received.append(msg)
            if not self.silent:
                self._handle(msg, now)

    def poll(self, now: float) -> bytes:
        if (self.rerequest and self._incoming is not None
                and now - self._request_at >= 0.5):
            self._request(now)
        if self.stream:
            self.send(self.codec.mav.local_position_ned_encode(
                int(now * 1000), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        out, self._out = b"".join(self._out), []
        return out

    def send(self, msg: MAVLinkMessage) -> None:
        if not self.drop_out(msg):
            self._out.append(self.codec.encode(msg))

    def heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        self.send(self.codec.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
            int(self.mode), mavlink.MAV_STATE_STANDBY,
        ))

    def _request(self, now: float) -> None:
        self._request_at = now
        encode = (self.codec.mav.mission_request_int_encode if self.request_int
                  else self.codec.mav.mission_request_encode)
        self.send(encode(255, 190, self._expected, mavlink.MAV_MISSION_TYPE_MISSION))

    def _finish(self) -> None:
        self.mission, self._incoming = self._incoming or [], None
        self.send(self.codec.mav.mission_ack_encode(
            255, 190, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION))

    def _handle(self, msg: MAVLinkMessage, now: float) -> None:
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self.counts_received += 1
            if self.reject_with is not None:
                self.send(self.codec.mav.mission_ack_encode(255, 190, self.reject_with))
                return
            self._incoming, self._expected, self._total = [], 0, msg.count
            if msg.count == 0:
                self._finish()
            else:
                self._request(now)
        elif kind == "MISSION_ITEM_INT" and self._incoming is not None:
            if msg.seq != self._expected:
                return
            self._incoming.append(MissionItem.from_msg(msg))
            self._expected += 1
            if self._expected < self._total:
                self._request(now)
            else:
                self._finish()
        elif kind == "COMMAND_LONG":
            result = mavlink.MAV_RESULT_ACCEPTED
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 == 1.0
            elif msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                self.mode = CopterMode(int(msg.param2))
            elif msg.command == mavlink.MAV_CMD_NAV_TAKEOFF and not self.armed:
                result = mavlink.MAV_RESULT_FAILED
            self.send(self.codec.mav.command_ack_encode(msg.command, result, 0, 0, 255, 190))


def run(gcs: GroundStation, vehicle: FakeVehicle, start: float, until: float,
        step: float = 0.05, stop: Callable[[], bool] = lambda: False) -> float:
    """Pump both ends in memory until `stop()` or `until`; returns the time reached."""
    now = start
    while now < until and not stop():
        vehicle.receive(gcs.poll(now), now)
        gcs.receive(vehicle.poll(now), now)
        now = round(now + step, 6)
    return now


def sent(vehicle: FakeVehicle, kind: str) -> list[MAVLinkMessage]:
    return [m for m in vehicle.received if m.get_type() == kind]


def mission(n: int) -> list[MissionItem]:
    home = MissionItem(0, mavlink.MAV_FRAME_GLOBAL, 16, x=-353632620, y=1491652370, z=584.0,
                       current=1)
    wps = [MissionItem(i, REL, 16, param1=0.5, x=-353632620 + 1000 * i, y=1491652370 - 700 * i,
                       z=10.0 + i) for i in range(1, n)]
    return [home, *wps]


def uploaded(gcs: GroundStation) -> Callable[[], bool]:
    return lambda: gcs.upload_state != "in_progress"


def test_heartbeat_is_gcs_at_1_hz() -> None:
    gcs, vehicle = GroundStation(now=10.0), FakeVehicle()
    run(gcs, vehicle, 10.0, 13.0)
    beats = sent(vehicle, "HEARTBEAT")
    assert len(beats) == 3
    assert {(b.type, b.autopilot) for b in beats} == {
        (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)}
    assert {(b.get_srcSystem(), b.get_srcComponent()) for b in beats} == {(255, 190)}


def test_upload_answers_mission_request_with_item_int() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle()
    items = mission(5)
    gcs.upload_mission(items, 0.0)
    assert gcs.upload_state == "in_progress"
    end = run(gcs, vehicle, 0.0, 5.0, stop=uploaded(gcs))

    assert gcs.upload_state == "accepted"
    assert gcs.upload_error is None
    assert vehicle.mission == items
    assert vehicle.counts_received == 1
    assert [m.seq for m in sent(vehicle, "MISSION_ITEM_INT")] == [0, 1, 2, 3, 4]
    assert all(m.mission_type == mavlink.MAV_MISSION_TYPE_MISSION
               for m in sent(vehicle, "MISSION_ITEM_INT"))
    assert end < 0.5  # one exchange per 50 ms step, no timeout waited


def test_upload_answers_mission_request_int_too() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle(request_int=True)
    gcs.upload_mission(mission(3), 0.0)
    run(gcs, vehicle, 0.0, 5.0, stop=uploaded(gcs))
    assert gcs.upload_state == "accepted"
    assert vehicle.mission == mission(3)


def test_dropped_items_are_recovered_by_vehicle_rerequest() -> None:
    drop = drop_first("MISSION_ITEM_INT", n=2, seq=2)
    gcs, vehicle = GroundStation(), FakeVehicle(drop_in=drop)
    gcs.upload_mission(mission(5), 0.0)
    end = run(gcs, vehicle, 0.0, 10.0, stop=uploaded(gcs))

    assert gcs.upload_state == "accepted"
    assert vehicle.mission == mission(5)
    assert vehicle.counts_received == 1
    assert [m.seq for m in sent(vehicle, "MISSION_ITEM_INT")] == [0, 1, 2, 3, 4]
    assert 1.0 <= end < 1.5  # two 0.5 s re-requests


def test_dropped_item_without_rerequest_is_recovered_by_count_resend() -> None:
    drop = drop_first("MISSION_ITEM_INT", seq=3)
    gcs, vehicle = GroundStation(), FakeVehicle(rerequest=False, drop_in=drop)
    gcs.upload_mission(mission(5), 0.0)
    end = run(gcs, vehicle, 0.0, 10.0, stop=uploaded(gcs))

    assert gcs.upload_state == "accepted"
    assert vehicle.mission == mission(5)
    assert vehicle.counts_received == 2
    assert 1.0 <= end < 1.6  # one 1 s MISSION_COUNT timeout


def test_lost_mission_count_is_resent() -> None:
    drop = drop_first("MISSION_COUNT", n=3)
    gcs, vehicle = GroundStation(), FakeVehicle(drop_in=drop)
    gcs.upload_mission(mission(2), 0.0)
    end = run(gcs, vehicle, 0.0, 10.0, stop=uploaded(gcs))
    assert gcs.upload_state == "accepted"
    assert 3.0 <= end < 3.3


def test_lost_final_ack_restarts_the_upload() -> None:
    drop_ack = drop_first("MISSION_ACK")
    gcs, vehicle = GroundStation(), FakeVehicle(drop_out=drop_ack)
    gcs.upload_mission(mission(3), 0.0)
    run(gcs, vehicle, 0.0, 10.0, stop=uploaded(gcs))
    assert gcs.upload_state == "accepted"
    assert vehicle.counts_received == 2
    assert vehicle.mission == mission(3)


def test_silent_vehicle_fails_after_five_counts() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle(silent=True)
    gcs.upload_mission(mission(3), 0.0)
    end = run(gcs, vehicle, 0.0, 20.0, stop=uploaded(gcs))

    assert gcs.upload_state == "failed"
    assert len(sent(vehicle, "MISSION_COUNT")) == 5
    assert 5.0 <= end < 5.2
    assert gcs.upload_error is not None and "timed out" in gcs.upload_error


def test_rejected_upload_names_the_result() -> None:
    gcs = GroundStation()
    vehicle = FakeVehicle(reject_with=mavlink.MAV_MISSION_NO_SPACE)
    gcs.upload_mission(mission(3), 0.0)
    run(gcs, vehicle, 0.0, 5.0, stop=uploaded(gcs))
    assert gcs.upload_state == "failed"
    assert gcs.upload_error == "vehicle rejected the mission: MAV_MISSION_NO_SPACE"


def test_empty_upload_and_misnumbered_items() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle()
    gcs.upload_mission([], 0.0)
    run(gcs, vehicle, 0.0, 2.0, stop=uploaded(gcs))
    assert gcs.upload_state == "accepted"
    with pytest.raises(ValueError, match="seq 0, 1, 2"):
        gcs.upload_mission([MissionItem(1, REL, 16)], 2.0)


def test_commands_and_vehicle_state() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle()
    assert (gcs.vehicle_mode, gcs.vehicle_armed, gcs.local_position) == (None, False, None)

    gcs.set_mode(CopterMode.GUIDED, 0.0)
    gcs.arm(0.0)
    gcs.takeoff(12.5, 0.0)
    run(gcs, vehicle, 0.0, 0.2)
    vehicle.heartbeat()
    vehicle.send(vehicle.codec.mav.local_position_ned_encode(1000, 1.5, -2.0, -12.25, 0, 0, 0))
    run(gcs, vehicle, 0.2, 0.3)

    longs = {m.command: m for m in sent(vehicle, "COMMAND_LONG")}
    assert (longs[176].param1, longs[176].param2) == (1.0, 4.0)
    assert longs[400].param1 == 1.0
    assert longs[22].param7 == 12.5
    assert {(m.target_system, m.target_component) for m in longs.values()} == {(1, 1)}
    assert gcs.last_ack == {176: 0, 400: 0, 22: 0}
    assert gcs.pending_commands == frozenset()
    assert gcs.vehicle_mode == CopterMode.GUIDED
    assert gcs.vehicle_armed is True
    assert gcs.local_position == (1.5, -2.0, -12.25)
    assert (1, 1) in gcs.heartbeats

    gcs.disarm(0.3)
    run(gcs, vehicle, 0.3, 0.4)
    vehicle.heartbeat()
    run(gcs, vehicle, 0.4, 0.5)
    assert gcs.vehicle_armed is False


def test_command_result_is_recorded() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle()
    gcs.takeoff(10.0, 0.0)  # not armed: the fake refuses
    run(gcs, vehicle, 0.0, 0.2)
    assert gcs.last_ack[mavlink.MAV_CMD_NAV_TAKEOFF] == mavlink.MAV_RESULT_FAILED


def test_command_is_retried_with_confirmation_after_a_lost_ack() -> None:
    gcs = GroundStation()
    vehicle = FakeVehicle(drop_out=drop_first("COMMAND_ACK", n=2))
    gcs.arm(0.0)
    end = run(gcs, vehicle, 0.0, 10.0, stop=lambda: 400 in gcs.last_ack)

    longs = sent(vehicle, "COMMAND_LONG")
    assert [m.confirmation for m in longs] == [0, 1, 2]
    assert gcs.last_ack == {400: mavlink.MAV_RESULT_ACCEPTED}
    assert gcs.pending_commands == frozenset()
    assert 2.0 <= end < 2.2


def test_command_gives_up_after_five_tries() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle(silent=True)
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, (1.0, 5.0), 0.0)
    assert gcs.pending_commands == {176}
    run(gcs, vehicle, 0.0, 10.0)
    assert [m.confirmation for m in sent(vehicle, "COMMAND_LONG")] == [0, 1, 2, 3, 4]
    assert gcs.command_timeouts == [176]
    assert gcs.pending_commands == frozenset()
    assert 176 not in gcs.last_ack


def test_command_rejects_more_than_seven_params() -> None:
    with pytest.raises(ValueError, match="at most 7"):
        GroundStation().command(400, (0.0,) * 8, 0.0)


def test_garbage_is_ignored_and_counted() -> None:
    gcs, vehicle = GroundStation(), FakeVehicle()
    vehicle.heartbeat()
    vehicle.send(vehicle.codec.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Hello"))
    frames = vehicle.poll(0.0)
    noise = b"garbage without a start byte \x00\x01\x02"
    gcs.receive(noise + frames[:7], 1.0)  # a frame split across reads, after garbage
    gcs.receive(frames[7:] + noise, 1.5)
    assert gcs.bad_frames > 0
    assert gcs.vehicle_mode == CopterMode.STABILIZE
    assert gcs.statustexts == [(1.5, 1, 1, mavlink.MAV_SEVERITY_WARNING, "Hello")]


def test_upload_survives_garbage_that_swallows_frames() -> None:
    # A fake 0xFD start byte with length 254 makes pymavlink eat the next ~270 bytes of good
    # frames; with telemetry streaming (as a vehicle does) the retries carry the upload through.
    gcs, vehicle = GroundStation(), FakeVehicle(stream=True)
    gcs.upload_mission(mission(4), 0.0)
    now = run(gcs, vehicle, 0.0, 0.1)
    gcs.receive(bytes(range(256)), now)
    end = run(gcs, vehicle, now, 10.0, stop=uploaded(gcs))
    assert gcs.bad_frames > 0
    assert end > 0.5  # requests were lost and re-sent
    assert gcs.upload_state == "accepted"
    assert vehicle.mission == mission(4)


def test_statustexts_from_any_component_and_state_only_from_target() -> None:
    gcs = GroundStation()
    companion = Codec(1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    other = Codec(2, 1)
    data = b"".join([
        companion.encode(companion.mav.statustext_encode(6, b"avoidd: ready")),
        companion.encode(companion.mav.heartbeat_encode(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)),
        other.encode(other.mav.local_position_ned_encode(0, 9.0, 9.0, 9.0, 0, 0, 0)),
        other.encode(other.mav.heartbeat_encode(2, 3, 129, 5, 4)),
    ])
    gcs.receive(data, 2.0)
    assert gcs.statustexts == [(2.0, 1, 191, 6, "avoidd: ready")]
    assert set(gcs.heartbeats) == {(1, 191), (2, 1)}
    assert (gcs.vehicle_mode, gcs.vehicle_armed, gcs.local_position) == (None, False, None)


def test_get_timer_tracks_heartbeat_and_retries() -> None:
    gcs = GroundStation(now=5.0)
    assert gcs.get_timer() == 5.0
    gcs.poll(5.0)
    assert gcs.get_timer() == 6.0
    gcs.arm(5.2)
    assert gcs.get_timer() == 6.0
    gcs.poll(5.5)
    gcs.upload_mission(mission(2), 5.5)
    gcs.poll(6.0)
    assert gcs.get_timer() == pytest.approx(6.2)
