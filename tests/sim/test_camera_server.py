"""Depth frames over the camera socket: rate on the sim clock, stamps, slow clients, SITL mode."""

from __future__ import annotations

import argparse
import asyncio
import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from avoidd.geometry import camera_mount, rotation_from_euler
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.sensing.wire import HEADER, FrameHeader, pack_frame, unpack_depth, unpack_header
from avoidd.sim.camera_server import CameraServer
from avoidd.sim.camera_task import (
    CameraArgError,
    CameraSetup,
    add_camera_arguments,
    parse_camera_args,
    run_camera,
    start_camera,
    true_body_pose,
)
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.external_camera import PoseRateLog, ReportedPoses, run_external_camera
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.vehicle import SimVehicle
from avoidd.sim.world import World, load_world

pytestmark = pytest.mark.realtime

SMALL = CameraModel(width=64, height=48, fx=38.2, fy=38.2, cx=32.0, cy=24.0).without_noise()
PERIOD = 1.0 / SMALL.fps


def _wall_world(tmp_path: Path) -> World:
    path = tmp_path / "wall.yaml"
    path.write_text("home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}\nfloor: false\n"
                    "obstacles:\n  - {type: box, center_ned: [3.5, 0, 0], size_m: [1, 40, 40]}\n")
    return load_world(path)


async def _read_frame(reader: asyncio.StreamReader) -> tuple[FrameHeader, np.ndarray]:
    header = unpack_header(await reader.readexactly(HEADER.size))
    return header, unpack_depth(header, await reader.readexactly(header.payload_bytes))


async def _until(condition, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        await asyncio.sleep(0.002)


class _Collector:
    def __init__(self, reader: asyncio.StreamReader) -> None:
        self.frames: list[tuple[FrameHeader, np.ndarray]] = []
        self.task = asyncio.create_task(self._run(reader))

    async def _run(self, reader: asyncio.StreamReader) -> None:
        while True:
            self.frames.append(await _read_frame(reader))


def test_frames_at_fps_of_the_simulated_clock(tmp_path: Path) -> None:
    async def scenario() -> tuple[list, object]:
        fake = {"t": 0.0}
        vehicle = SimVehicle(SimOptions(), now=0.0)
        setup = CameraSetup(_wall_world(tmp_path), SMALL, camera_mount((0.1, 0, 0)),
                            str(tmp_path / "cam.sock"))
        run = await start_camera(setup, vehicle, lambda: fake["t"], in_process=True)
        reader, writer = await asyncio.open_unix_connection(setup.socket_path)
        await _until(lambda: run.server.clients)
        got = _Collector(reader)
        for k in range(1, 46):  # 1.5 s of sim time, however long the wall clock takes
            fake["t"] = k * PERIOD + 0.001
            await _until(lambda k=k: len(got.frames) >= k)
        await asyncio.sleep(0.05)
        got.task.cancel()
        writer.close()
        await run.close()
        return got.frames, run.stats

    frames, stats = asyncio.run(scenario())
    assert len(frames) == 45 and stats.skipped == 0
    assert [h.seq for h, _ in frames] == list(range(45))
    for k, (h, depth) in enumerate(frames, start=1):
        frame_time_us = (k * PERIOD + 0.001) * 1e6
        # stamped with the time of the physics state it shows: at most one 5 ms step earlier
        assert frame_time_us - 5000 - 1 <= h.t_boot_us <= frame_time_us
        assert (h.width, h.height, h.cx) == (64, 48, 32.0)
        assert (h.fx, h.depth_scale_m) == (pytest.approx(38.2), pytest.approx(0.001))
        assert depth[24, 32] == 2900  # the wall 3 m ahead, the camera 0.1 m forward
    assert not (tmp_path / "cam.sock").exists()


def test_run_camera_returns_its_stats_on_stop(tmp_path: Path) -> None:
    async def scenario():
        fake = {"t": 0.0}
        stop = asyncio.Event()
        path = str(tmp_path / "cam.sock")
        task = asyncio.create_task(run_camera(
            SimVehicle(SimOptions(), now=0.0), _wall_world(tmp_path), SMALL,
            camera_mount((0.1, 0, 0)), path, lambda: fake["t"], stop, in_process=True))
        await _until(lambda: Path(path).exists())
        reader, writer = await asyncio.open_unix_connection(path)
        got = _Collector(reader)
        for k in range(1, 6):
            await asyncio.sleep(0.02)
            fake["t"] = k * PERIOD
            await _until(lambda k=k: len(got.frames) >= min(k, 4))
        stop.set()
        stats = await asyncio.wait_for(task, 5.0)
        got.task.cancel()
        writer.close()
        return stats

    stats = asyncio.run(scenario())
    assert stats.frames >= 4 and stats.mean_render_ms > 0.0
    assert not (tmp_path / "cam.sock").exists()


def test_time_scale_multiplies_the_frame_rate(tmp_path: Path) -> None:
    """With the real (child process) renderer and a clock running 4x the wall clock."""
    async def scenario() -> tuple[int, int, float]:
        loop = asyncio.get_running_loop()
        start = loop.time()
        vehicle = SimVehicle(SimOptions(), now=0.0)
        setup = CameraSetup(_wall_world(tmp_path), SMALL, camera_mount((0.1, 0, 0)),
                            str(tmp_path / "cam.sock"))
        run = await start_camera(setup, vehicle, lambda: 4.0 * (loop.time() - start))
        reader, writer = await asyncio.open_unix_connection(setup.socket_path)
        await _until(lambda: run.server.clients)
        got = _Collector(reader)
        t0 = loop.time()
        await asyncio.sleep(0.5)
        wall = loop.time() - t0
        got.task.cancel()
        writer.close()
        await run.close()
        return len(got.frames), run.stats.skipped, wall

    frames, skipped, wall_s = asyncio.run(scenario())
    expected = 4.0 * wall_s * SMALL.fps  # 60 frames in half a wall second
    assert frames + skipped == pytest.approx(expected, abs=4)
    assert frames >= 0.8 * expected


def test_rendering_does_not_stall_the_event_loop(tmp_path: Path) -> None:
    """open3d holds the GIL while casting: full frames are rendered in a child process, so
    the simulator's loop keeps ticking (in-process rendering gave a p95 gap of 24-35 ms)."""
    async def scenario() -> np.ndarray:
        loop = asyncio.get_running_loop()
        start = loop.time()
        vehicle = SimVehicle(SimOptions(), now=0.0)
        world = load_world(Path(__file__).parents[2] / "worlds" / "factory_line.yaml")
        setup = CameraSetup(world, CameraModel(), camera_mount((0.1, 0, 0)),
                            str(tmp_path / "cam.sock"))
        run = await start_camera(setup, vehicle, lambda: loop.time() - start)
        reader, writer = await asyncio.open_unix_connection(setup.socket_path)
        got = _Collector(reader)
        gaps, last = [], loop.time()
        end = last + 1.0
        while loop.time() < end or len(got.frames) < 10:
            await asyncio.sleep(0.002)
            now = loop.time()
            gaps.append(now - last)
            last = now
        got.task.cancel()
        writer.close()
        await run.close()
        assert got.frames[-1][0].width == 640
        return np.array(gaps)

    gaps = asyncio.run(scenario())
    assert np.percentile(gaps, 95) < 0.015


def test_true_pose_includes_roll_and_pitch() -> None:
    vehicle = SimVehicle(SimOptions(), now=0.0)
    airframe = vehicle.autopilot.airframe
    airframe.on_ground = False
    airframe.pos_ned[:] = [1.0, 2.0, -3.0]
    airframe.yaw_rad = 0.5
    airframe.thrust_acc_ned[:] = [2.0 * math.cos(0.5), 2.0 * math.sin(0.5), 0.0]
    t_s, pose = true_body_pose(vehicle)
    pitch = math.atan2(-2.0, 9.80665)  # nose down to accelerate forward
    np.testing.assert_allclose(pose.translation, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(pose.rotation, rotation_from_euler(0.0, pitch, 0.5), atol=1e-12)
    assert t_s == 0.0


def test_a_stalled_client_loses_frames_and_blocks_nobody(tmp_path: Path) -> None:
    async def scenario() -> dict:
        server = CameraServer(str(tmp_path / "cam.sock"))
        await server.start()
        _stalled_reader, stalled = await asyncio.open_unix_connection(server.path)
        reader, writer = await asyncio.open_unix_connection(server.path)
        await _until(lambda: len(server.clients) == 2)
        got = _Collector(reader)
        depth = np.full((480, 640), 1234, dtype=np.uint16)
        slowest_publish = 0.0
        for seq in range(40):
            frame = pack_frame(FrameHeader(seq, seq * 33333, 640, 480, 382.0, 382.0, 320.0,
                                           240.0, 0.001), depth)
            start = time.perf_counter()
            server.publish(frame)
            slowest_publish = max(slowest_publish, time.perf_counter() - start)
            await _until(lambda seq=seq: len(got.frames) > seq)
        backlog = max(t.get_write_buffer_size() for t in
                      (c.writer.transport for c in server._clients))
        stats = sorted(server.clients, key=lambda s: s.dropped)
        got.task.cancel()
        stalled.close()
        writer.close()
        await server.close()
        return dict(stats=stats, frames=got.frames, slowest=slowest_publish, backlog=backlog,
                    frame_bytes=len(frame))

    r = asyncio.run(scenario())
    reading, stalled = r["stats"]
    assert reading.sent == 40 and reading.dropped == 0
    assert [h.seq for h, _ in r["frames"]] == list(range(40))
    assert (r["frames"][-1][1] == 1234).all()
    assert stalled.dropped >= 30 and stalled.sent + stalled.dropped == 40
    assert r["backlog"] <= 3 * r["frame_bytes"]  # bounded: never the whole backlog
    assert r["slowest"] < 0.05


def test_stale_socket_is_replaced_but_a_live_one_or_a_file_is_not(tmp_path: Path) -> None:
    path = tmp_path / "cam.sock"
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(path))
    stale.close()  # the file stays, nobody listens: a crashed run

    async def scenario() -> None:
        server = CameraServer(str(path))
        await server.start()
        with pytest.raises(OSError, match="another camera server is listening"):
            await CameraServer(str(path)).start()
        await server.close()
        assert not path.exists()
        path.write_text("not a socket")
        with pytest.raises(OSError, match="exists and is not a socket"):
            await CameraServer(str(path)).start()
        assert path.read_text() == "not a socket"

    asyncio.run(scenario())


# --- external autopilot ----------------------------------------------------------------------
def _pose_messages(autopilot: Codec, t_ms: int, north_m: float, yaw_rad: float) -> bytes:
    mav = autopilot.mav
    return (autopilot.encode(mav.local_position_ned_encode(t_ms, north_m, 0.0, -2.0, 1.0, 0, 0))
            + autopilot.encode(mav.attitude_encode(t_ms, 0.0, 0.0, yaw_rad, 0, 0, 0)))


def test_reported_poses_are_interpolated_at_frame_times() -> None:
    autopilot, camera = Codec(1, 1), Codec(1, 100)
    poses = ReportedPoses(fps=30.0)
    due = []
    for i in range(51):  # 50 Hz for 1 s, flying north at 1 m/s, yaw crossing +-pi
        t_ms = 10_000 + 20 * i
        yaw = math.pi - 0.05 + 0.002 * i
        for msg in camera.decode(_pose_messages(autopilot, t_ms, t_ms / 1000.0,
                                                (yaw + math.pi) % (2 * math.pi) - math.pi)):
            poses.observe(msg)
        frame = poses.due_frame()
        if frame is not None:
            due.append(frame)
    times = [t for t, _ in due]
    assert times[0] == pytest.approx(10.0) and len(due) == 31 and poses.skipped == 0
    np.testing.assert_allclose(np.diff(times), 1 / 30, atol=1e-9)
    for t, pose in due:
        assert pose.translation[0] == pytest.approx(t, abs=1e-5)  # north = t (float32)
        yaw = math.pi - 0.05 + 0.1 * (t - 10.0)  # unwrapped truth
        assert math.cos(math.atan2(pose.rotation[1, 0], pose.rotation[0, 0]) - yaw) == \
            pytest.approx(1.0, abs=1e-9)
    # another system's or component's reports are ignored; a reboot starts over
    other = Codec(2, 1)
    for msg in camera.decode(_pose_messages(other, 99_000, 5.0, 0.0)):
        poses.observe(msg)
    assert poses.due_frame() is None
    for msg in camera.decode(_pose_messages(autopilot, 500, 0.0, 0.0)):
        poses.observe(msg)
    assert poses.reboots == 1


def test_the_rate_log_tells_which_pose_stream_slowed() -> None:
    """Every 10 s the external camera logs the rates of what it renders from: a camera that
    waits for both streams shows which of them fell behind."""
    autopilot, camera = Codec(1, 1), Codec(1, 100)
    poses = ReportedPoses(fps=15.0)
    rates = PoseRateLog(0.0)
    for i in range(100):  # 10 s: positions at 10 Hz, attitudes at 2 Hz
        mav = autopilot.mav
        data = autopilot.encode(mav.local_position_ned_encode(100 * i, 0, 0, -2, 0, 0, 0))
        if i % 5 == 0:
            data += autopilot.encode(mav.attitude_encode(100 * i, 0, 0, 0, 0, 0, 0))
        for msg in camera.decode(data):
            poses.observe(msg)
        assert rates.due(0.1 * i, poses, 0) is None
    line = rates.due(10.0, poses, 20, 3)
    assert line is not None
    assert "LOCAL_POSITION_NED 10.0/s" in line and "ATTITUDE 2.0/s" in line
    assert "frames 2.0/s" in line
    assert "3 not sent to slow clients" in line  # published is not received
    assert rates.due(10.5, poses, 20, 3) is None
    assert "0 not sent" in rates.due(20.0, poses, 40, 3)  # counts since the last line



class _Autopilot(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.codec = Codec(1, 1)
        self.received: list = []

    def datagram_received(self, data: bytes, addr) -> None:
        self.received.extend(self.codec.decode(data))


def test_external_camera_renders_the_reported_pose(tmp_path: Path) -> None:
    async def scenario() -> tuple[list, list]:
        port = free_port()
        sock_path = str(tmp_path / "ext.sock")
        stop = asyncio.Event()
        task = asyncio.create_task(run_external_camera(
            f"udpin:127.0.0.1:{port}", _wall_world(tmp_path), SMALL,
            camera_mount((0.1, 0, 0)), sock_path, stop, in_process=True))
        await _until(lambda: Path(sock_path).exists())
        reader, writer = await asyncio.open_unix_connection(sock_path)
        got = _Collector(reader)
        loop = asyncio.get_running_loop()
        autopilot = _Autopilot()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: autopilot, remote_addr=("127.0.0.1", port))
        await asyncio.sleep(0.05)
        for i in range(26):  # 0.5 s of autopilot time, sent as fast as it is taken
            t_ms = 2000 + 20 * i
            transport.sendto(_pose_messages(autopilot.codec, t_ms, 1.0, 0.0))
            await asyncio.sleep(0.02)
        await _until(lambda: len(got.frames) >= 10)
        stop.set()
        await asyncio.wait_for(task, 5.0)
        got.task.cancel()
        writer.close()
        transport.close()
        return got.frames, autopilot.received

    frames, sent_back = asyncio.run(scenario())
    stamps = [h.t_boot_us for h, _ in frames]
    assert stamps[0] == pytest.approx(2_000_000, abs=1)
    assert all(abs(s * 30 / 1e6 - round(s * 30 / 1e6)) < 1e-4 for s in stamps)  # k / 30 s
    assert [h.seq for h, _ in frames] == list(range(len(frames)))
    assert frames[0][1][24, 32] == 1900  # from 1 m north, 0.1 m forward, to the wall at 3 m
    kinds = {m.get_type() for m in sent_back}
    assert "HEARTBEAT" in kinds
    intervals = [m for m in sent_back if m.get_type() == "COMMAND_LONG"]
    assert {int(m.param1) for m in intervals} == {mavlink.MAVLINK_MSG_ID_ATTITUDE,
                                                  mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED}


# --- `avoidd sim` options --------------------------------------------------------------------
def _parse(*argv: str) -> CameraSetup | None:
    parser = argparse.ArgumentParser()
    add_camera_arguments(parser)
    return parse_camera_args(parser.parse_args(list(argv)))


def test_camera_options(tmp_path: Path) -> None:
    world = str(Path(__file__).parents[2] / "worlds" / "single_obstacle.yaml")
    assert _parse() is None
    setup = _parse("--world", world, "--camera-socket", str(tmp_path / "c.sock"))
    assert setup.model == CameraModel() and setup.world.name == "single_obstacle"
    np.testing.assert_allclose(setup.mount.translation, [0.10, 0.0, -0.10])
    quiet = _parse("--world", world, "--camera-socket", "c.sock", "--no-camera-noise",
                   "--camera-resolution", "848x480", "--camera-mount", "0.2,0,-0.05,0,-10,0")
    assert quiet.model == CameraModel.d435(848, 480).without_noise()
    np.testing.assert_allclose(quiet.mount.rotation @ [0, 0, 1],  # optical axis, in body FRD
                               [np.cos(np.radians(10)), 0, np.sin(np.radians(10))], atol=1e-12)
    bad = tmp_path / "bad.yaml"
    bad.write_text("home: {lat_deg: 45, lon_deg: 7, alt_m: 0}\nflor: true\n")
    cases = {
        ("--camera-socket", "c.sock"): "--camera-socket: needs --world",
        ("--world", world): "--camera-socket: required with --world",
        ("--world", str(bad), "--camera-socket", "c"): f"--world: {bad}:2: flor: unknown key",
        ("--world", world, "--camera-socket", "c", "--camera-resolution", "640"):
            "--camera-resolution: expected WxH",
        ("--world", world, "--camera-socket", "c", "--camera-resolution", "1024x768"):
            "--camera-resolution: 1024x768 is not a D435 depth mode",
        ("--world", world, "--camera-socket", "c", "--camera-mount", "1,2,3"):
            "--camera-mount: expected six numbers",
    }
    for argv, message in cases.items():
        with pytest.raises(CameraArgError) as info:
            _parse(*argv)
        assert str(info.value).startswith(message), str(info.value)
