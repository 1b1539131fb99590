"""The external camera against an autopilot that, like a stock ArduPilot Copter, streams only
HEARTBEAT until asked: it learns the autopilot from the heartbeat, asks, falls back to
REQUEST_DATA_STREAM for firmware that ignores or refuses SET_MESSAGE_INTERVAL, and asks again
after a link loss. Pure logic with time passed in, plus one loopback flight."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from avoidd.geometry import camera_mount
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.sensing.wire import HEADER, unpack_header
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.external_camera import ReportedPoses, run_external_camera
from avoidd.sim.ports import free_port
from avoidd.sim.stream_requests import DATA_STREAM, INTERVAL, StreamRequests
from avoidd.sim.world import load_world

CAMERA = Codec(1, mavlink.MAV_COMP_ID_CAMERA)
KIND_OF_ID = {mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "LOCAL_POSITION_NED",
              mavlink.MAVLINK_MSG_ID_ATTITUDE: "ATTITUDE"}
KIND_OF_STREAM = {mavlink.MAV_DATA_STREAM_POSITION: "LOCAL_POSITION_NED",
                  mavlink.MAV_DATA_STREAM_EXTRA1: "ATTITUDE"}


class QuietCopter:
    """Streams nothing but HEARTBEAT until asked. `interval`: what it does with
    SET_MESSAGE_INTERVAL: "ack" (obeys, ACCEPTED), "refuse" (UNSUPPORTED) or "ignore"."""

    def __init__(self, interval: str = "ack") -> None:
        self.codec = Codec(1, mavlink.MAV_COMP_ID_AUTOPILOT1)
        self.interval = interval
        self.rates_hz: dict[str, float] = {}
        self.boot_s = 0.0
        self._next: dict[str, float] = {}
        self.asked_with: set[str] = set()

    def reboot(self, now: float) -> None:
        self.rates_hz.clear()
        self.boot_s = now

    def receive(self, data: bytes) -> bytes:
        out = b""
        for msg in self.codec.decode(data):
            kind = msg.get_type()
            if kind == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                self.asked_with.add(INTERVAL)
                if self.interval == "ignore":
                    continue
                result = mavlink.MAV_RESULT_UNSUPPORTED
                if self.interval == "ack":
                    self.rates_hz[KIND_OF_ID[int(msg.param1)]] = 1e6 / msg.param2
                    result = mavlink.MAV_RESULT_ACCEPTED
                out += self.codec.encode(self.codec.mav.command_ack_encode(
                    msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
            elif kind == "REQUEST_DATA_STREAM":
                self.asked_with.add(DATA_STREAM)
                self.rates_hz[KIND_OF_STREAM[msg.req_stream_id]] = msg.req_message_rate
        return out

    def tick(self, now: float) -> bytes:
        mav, out = self.codec.mav, b""
        t_ms = round((now - self.boot_s) * 1000)
        if now >= self._next.get("HEARTBEAT", 0.0):
            self._next["HEARTBEAT"] = now + 1.0
            out += self.codec.encode(mav.heartbeat_encode(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4,
                mavlink.MAV_STATE_STANDBY))
        for kind, rate_hz in self.rates_hz.items():
            if now < self._next.get(kind, 0.0):
                continue
            self._next[kind] = now + 1.0 / rate_hz
            if kind == "LOCAL_POSITION_NED":
                out += self.codec.encode(mav.local_position_ned_encode(t_ms, 1, 0, -2, 0, 0, 0))
            else:
                out += self.codec.encode(mav.attitude_encode(t_ms, 0, 0, 0.3, 0, 0, 0))
        return out


class Camera:
    """The camera's side of the loop, as run_external_camera wires it."""

    def __init__(self, requests: StreamRequests) -> None:
        self.poses = ReportedPoses(fps=30.0)
        self.requests = requests
        self.frames: list[float] = []  # when each frame came due

    def step(self, now: float, incoming: bytes) -> bytes:
        for msg in CAMERA.decode(incoming):
            self.poses.observe(msg)
            if (msg.get_srcSystem(), msg.get_srcComponent()) == self.poses.source:
                self.requests.observe(msg, now, mavlink.MAV_COMP_ID_CAMERA)
        if self.poses.due_frame() is not None:
            self.frames.append(now)
        return b"".join(CAMERA.encode(m)
                        for m in self.requests.due(now, self.poses.source, CAMERA.mav))


def _fly(copter: QuietCopter, camera: Camera, start_s: float, end_s: float,
         silent: tuple[float, float] | None = None) -> None:
    """Run both in 10 ms steps; during `silent` the link carries nothing either way."""
    replies = b""
    for i in range(round((end_s - start_s) / 0.01)):
        now = start_s + 0.01 * i
        cut = silent is not None and silent[0] <= now < silent[1]
        incoming = b"" if cut else replies + copter.tick(now)
        sent = camera.step(now, incoming)
        replies = b"" if cut else copter.receive(sent)


@pytest.mark.parametrize("interval, method, first_frame_by_s", [
    ("ack", INTERVAL, 0.3),
    ("refuse", DATA_STREAM, 1.3),  # the refusal is the cue, no timeout waited out
    ("ignore", DATA_STREAM, 4.3),  # 3 s without streams, then the fallback
])
def test_frames_flow_once_a_silent_autopilot_is_asked(interval: str, method: str,
                                                      first_frame_by_s: float) -> None:
    copter, camera = QuietCopter(interval), Camera(StreamRequests(20.0))
    _fly(copter, camera, 0.0, 6.0)
    assert camera.poses.source == (1, mavlink.MAV_COMP_ID_AUTOPILOT1)
    assert camera.requests.method == method and camera.requests.flowing
    assert camera.frames and camera.frames[0] <= first_frame_by_s
    assert len([t for t in camera.frames if t >= 5.0]) >= 18  # 20 Hz poses: ~20 of 30 fps
    if interval == "ack":
        assert copter.asked_with == {INTERVAL}
    sent_by_then = camera.requests.requests_sent
    _fly(copter, camera, 6.0, 8.0)
    assert camera.requests.requests_sent == sent_by_then  # flowing: no more asking


def test_streams_too_slow_to_follow_a_flight_are_asked_up() -> None:
    copter, camera = QuietCopter("ack"), Camera(StreamRequests(20.0))
    copter.rates_hz.update({"LOCAL_POSITION_NED": 4.0, "ATTITUDE": 4.0})  # a port's SRn_ rates
    _fly(copter, camera, 0.0, 3.0)
    assert copter.asked_with == {INTERVAL} and copter.rates_hz["ATTITUDE"] == 20.0
    assert camera.requests.flowing


def test_a_ground_station_heartbeat_is_not_taken_for_the_autopilot() -> None:
    gcs = Codec(255, mavlink.MAV_COMP_ID_MISSIONPLANNER)
    poses = ReportedPoses(fps=30.0)
    heartbeat = gcs.encode(gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS,
                                                    mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    for msg in CAMERA.decode(heartbeat):
        poses.observe(msg)
    assert poses.source is None
    requests = StreamRequests(20.0)
    assert [m.get_type() for m in requests.due(0.0, poses.source, CAMERA.mav)] == ["HEARTBEAT"]


def test_it_asks_again_after_a_link_loss_and_a_reboot() -> None:
    copter, camera = QuietCopter("ack"), Camera(StreamRequests(20.0))
    _fly(copter, camera, 0.0, 6.0)
    assert camera.requests.flowing
    copter.reboot(6.0)  # comes back with every rate at 0, after 4 s of nothing on the link
    _fly(copter, camera, 6.0, 15.0, silent=(6.0, 10.0))
    assert any("link lost" in n for n in camera.requests.notes)
    assert camera.requests.flowing and camera.poses.reboots == 1
    assert len([t for t in camera.frames if t >= 13.0]) >= 36


def test_it_asks_again_when_the_streams_stop_but_heartbeats_go_on() -> None:
    copter, camera = QuietCopter("ack"), Camera(StreamRequests(20.0))
    _fly(copter, camera, 0.0, 3.0)
    copter.rates_hz.clear()  # another ground station turned them off
    _fly(copter, camera, 3.0, 8.0)
    assert any("stopped" in n for n in camera.requests.notes)
    assert camera.requests.flowing and [t for t in camera.frames if t >= 7.0]


def test_a_bad_rate_is_refused_with_one_line() -> None:
    with pytest.raises(ValueError, match="stream rate: must be > 0 Hz"):
        StreamRequests(0.0)


class _UdpCopter(asyncio.DatagramProtocol):
    def __init__(self, copter: QuietCopter) -> None:
        self.copter = copter
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        reply = self.copter.receive(data)
        if reply:
            self.transport.sendto(reply)


@pytest.mark.realtime
def test_loopback_frames_start_once_the_camera_asks(tmp_path: Path) -> None:
    world_path = tmp_path / "wall.yaml"
    world_path.write_text("home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}\nfloor: false\n"
                          "obstacles:\n  - {type: box, center_ned: [3.5, 0, 0], "
                          "size_m: [1, 40, 40]}\n")
    model = CameraModel(width=64, height=48, fx=38.2, fy=38.2, cx=32.0, cy=24.0).without_noise()

    async def scenario() -> tuple[int, QuietCopter]:
        port, sock_path, stop = free_port(), str(tmp_path / "ext.sock"), asyncio.Event()
        task = asyncio.create_task(run_external_camera(
            f"udpin:127.0.0.1:{port}", load_world(world_path), model, camera_mount((0.1, 0, 0)),
            sock_path, stop, requests=StreamRequests(30.0, fallback_after_s=0.5),
            in_process=True))
        deadline = time.monotonic() + 5.0
        while not Path(sock_path).exists() and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        reader, writer = await asyncio.open_unix_connection(sock_path)
        copter = QuietCopter("ignore")  # SET_MESSAGE_INTERVAL unknown: the fallback must work
        transport, udp = await asyncio.get_running_loop().create_datagram_endpoint(
            lambda: _UdpCopter(copter), remote_addr=("127.0.0.1", port))
        frames, t0 = 0, time.monotonic()
        while frames < 5 and time.monotonic() - t0 < 8.0:
            transport.sendto(copter.tick(time.monotonic() - t0) or b"")
            try:
                header = unpack_header(await asyncio.wait_for(reader.readexactly(HEADER.size),
                                                              0.01))
                await reader.readexactly(header.payload_bytes)
                frames += 1
            except asyncio.TimeoutError:
                pass
        stop.set()
        await asyncio.wait_for(task, 5.0)
        writer.close()
        transport.close()
        return frames, copter

    frames, copter = asyncio.run(scenario())
    assert copter.asked_with == {INTERVAL, DATA_STREAM}
    assert frames >= 5
