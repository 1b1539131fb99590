"""Flight recording from the live daemon and its deterministic replay: a short flight towards
a wall in the simulator is recorded, then replayed to the same map, every time."""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import shutil
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from perception_rig import WALL_3M, world_from_yaml

from avoidd.app import Daemon
from avoidd.cli import build_parser
from avoidd.cli import main as cli_main
from avoidd.clock import Clock
from avoidd.config import Config, default_config
from avoidd.geometry import camera_mount
from avoidd.mapping.snapshot import MapSnapshot, octree_from_snapshot
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.transport import make_link
from avoidd.perception.pose_ring import PoseSample
from avoidd.perception.worker import PerceptionProcess, PerceptionReport
from avoidd.replay import replay_recording
from avoidd.sensing.recording import FRAMES_INDEX, TLOG
from avoidd.sim.camera_task import CameraSetup
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.gcs import GroundStation
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.server import serve
from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.realtime

LAT, LON = 45.0628, 7.6590
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION = [  # take off to 1.5 m, then 1.5 m towards the wall: the camera moves while it maps
    MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                x=round(LAT * 1e7), y=round(LON * 1e7), z=240.0),
    MissionItem(1, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=1.5),
    MissionItem(2, REL, mavlink.MAV_CMD_NAV_WAYPOINT, x=round((LAT + 1.5 / 111195) * 1e7),
                y=round(LON * 1e7), z=1.5),
]



def _sim_config(tmp: Path, port: int) -> Config:
    config = default_config()
    return dataclasses.replace(
        config, link=dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{port}"),
        camera=dataclasses.replace(config.camera, source="sim",
                                   sim_socket=str(tmp / "camera.sock")),
        recording=dataclasses.replace(config.recording, flight_logs=False))


async def _wait(done: Callable[[], bool], timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > end:
            raise TimeoutError(f"no {what} within {timeout_s} s")
        await asyncio.sleep(0.05)


def _with_daemon(tmp: Path, record_dir: Path,
                 body: Callable[[Daemon, GroundStation], Awaitable[Any]]) -> Any:
    """The simulator with its camera, a ground station and the recording daemon, over UDP
    as in flight; `body` runs while they do."""
    port, gcs_port = free_port(), free_port()
    config = _sim_config(tmp, port)
    camera = CameraSetup(world_from_yaml(WALL_3M, tmp), CameraModel(seed=3),
                         camera_mount((0.10, 0.0, -0.10)), config.camera.sim_socket)

    async def scenario() -> Any:
        ready, stop = asyncio.Event(), asyncio.Event()
        sim = asyncio.create_task(serve(
            SimOptions(ekf_ready_s=0.5), tcp_port=None, camera=camera, ready=ready, stop=stop,
            udp_out=[("127.0.0.1", port), ("127.0.0.1", gcs_port)]))
        await ready.wait()
        daemon = Daemon(config, notifier=Notifier(None), record_dir=record_dir)
        run = asyncio.create_task(daemon.run())
        link = make_link(f"udpin:127.0.0.1:{gcs_port}")
        await link.open()
        gcs = GroundStation(now=time.monotonic())

        async def pump_in() -> None:
            while True:
                gcs.receive(await link.recv(), time.monotonic())
                link.confirm()  # only the simulator sends here: answer it

        async def pump_out() -> None:
            while True:
                link.send(gcs.poll(time.monotonic()))
                await asyncio.sleep(0.02)

        pumps = [asyncio.create_task(pump_in()), asyncio.create_task(pump_out())]
        try:
            return await body(daemon, gcs)
        finally:
            daemon.stop_requested.set()
            await run
            for pump in pumps:
                pump.cancel()
            await link.close()
            stop.set()
            await sim

    return asyncio.run(scenario())


@dataclasses.dataclass(frozen=True)
class Flight:
    folder: Path
    config: Config
    live: PerceptionReport


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> Flight:
    tmp = tmp_path_factory.mktemp("flight")
    folder = tmp / "recording"

    async def fly(daemon: Daemon, gcs: GroundStation) -> PerceptionReport:
        await _wait(lambda: gcs.vehicle_mode is not None, 10, "vehicle heartbeat")
        gcs.upload_mission(MISSION, time.monotonic())
        await _wait(lambda: gcs.upload_state == "accepted", 10, "mission upload")
        gcs.set_mode(CopterMode.GUIDED, time.monotonic())
        await _wait(lambda: gcs.vehicle_mode == CopterMode.GUIDED, 10, "GUIDED")
        end = time.monotonic() + 15
        while not gcs.vehicle_armed:  # refused until the EKF has a position
            assert time.monotonic() < end, "the vehicle would not arm"
            gcs.arm(time.monotonic())
            await asyncio.sleep(0.3)
        await _wait(lambda: any(t[4] == "avoidd: item 2 reached" for t in gcs.statustexts),
                    20, "item 2 reached")
        await asyncio.sleep(0.5)  # a last report of the map with the vehicle at the goal
        assert daemon.perception is not None and daemon.perception.latest is not None
        return daemon.perception.latest

    live = _with_daemon(tmp, folder, fly)
    return Flight(folder, default_config(), live)  # the camera mount the simulator used


def _occupied(snapshot: MapSnapshot) -> tuple[int, np.ndarray]:
    """(occupied voxels at the finest resolution, centres of the occupied leaves)."""
    tree = octree_from_snapshot(snapshot)
    count, centres = 0, []
    for leaf in tree.begin_leafs():
        if tree.isNodeOccupied(leaf):
            count += round((leaf.getSize() / snapshot.resolution_m) ** 3)
            centres.append(leaf.getCoordinate())
    return count, np.array(centres).reshape(-1, 3)


def test_a_recorded_flight_replays_to_the_same_map_every_time(flight):
    first = replay_recording(flight.folder, flight.config)
    second = replay_recording(flight.folder, flight.config)
    assert first.snapshot.binary == second.snapshot.binary
    assert first.frames == second.frames >= 30
    assert first.stats.inserted >= 30, first.stats
    assert first.track_ned[:, 0].max() > 1.2  # the poses came through the Companion: it flew
    count, centres = _occupied(first.snapshot)
    wall = centres[(np.abs(centres[:, 1]) < 1.0) & (centres[:, 2] < -0.3)]  # above the floor
    assert len(wall) > 100
    # Voxel centres sit on the 0.1 m grid; 0.15 admits one voxel either side of the face.
    assert np.all(np.abs(wall[:, 0] - 3.0) <= 0.15 + 1e-6), np.unique(wall[:, 0])
    live_count, _ = _occupied(flight.live.snapshot)
    assert abs(count - live_count) <= 0.1 * live_count, (count, live_count)


def test_the_daemon_flies_on_when_its_recording_folder_is_removed(tmp_path, caplog, capfd):
    folder = tmp_path / "recording"
    caplog.set_level(logging.ERROR)

    async def remove_folder_mid_flight(daemon: Daemon, gcs: GroundStation) -> None:
        assert daemon.recorder is not None and daemon.perception is not None
        await _wait(lambda: (folder / FRAMES_INDEX).exists()
                    and len((folder / FRAMES_INDEX).read_text().splitlines()) >= 5,
                    20, "recorded frames")
        gone = folder.rename(tmp_path / "gone")  # the worker's next write finds no folder
        shutil.rmtree(gone)  # and the tlog is unlinked under the writer
        await _wait(lambda: daemon.recorder.failed, 5, "recording error")
        messages, report = daemon.companion.session.messages_in, daemon.perception.latest
        await asyncio.sleep(1.0)
        assert not daemon.stop_requested.is_set()
        assert daemon.companion.session.messages_in > messages + 20  # MAVLink goes on
        assert daemon.companion.link_up
        assert daemon.perception.latest.t_s > report.t_s  # and so does perception
        assert daemon.perception.latest.stats["frames"] > report.stats["frames"]

    _with_daemon(tmp_path, folder, remove_folder_mid_flight)
    errors = [r for r in caplog.records if r.name == "avoidd.sensing.recording"]
    assert len(errors) == 1 and "recording stopped" in errors[0].getMessage(), errors
    worker_log = capfd.readouterr().err
    assert worker_log.count("recording stopped, perception goes on") == 1, worker_log


@pytest.fixture
def copy_of(flight, tmp_path) -> Path:
    folder = tmp_path / "copy"
    shutil.copytree(flight.folder, folder)
    return folder


def test_replay_cli_prints_the_stats_and_draws_the_map(copy_of, tmp_path, capsys):
    png = tmp_path / "map.png"
    assert cli_main(["replay", str(copy_of), "--png", str(png)]) == 0
    captured = capsys.readouterr()
    out = captured.out
    for word in ("frames:", "mapped", "no pose", "empty", "median", "p95", "leaves"):
        assert word in out, out
    assert png.read_bytes().startswith(b"\x89PNG")
    # Progress goes to stderr, plain lines off a terminal, and ends with every frame done.
    read = int(out.split("frames: ")[1].split()[0])
    last = captured.err.strip().splitlines()[-1]
    assert last.startswith(f"frames {read}/{read} (100 %)") and last.endswith("done"), last
    assert "\r" not in captured.err


def test_replay_cli_names_a_garbage_line_in_the_frame_index(copy_of, capsys):
    index = copy_of / FRAMES_INDEX
    lines = index.read_text().splitlines()
    index.write_text("\n".join([lines[0], "{not json", *lines[1:]]) + "\n")
    assert cli_main(["replay", str(copy_of)]) == 2
    assert f"{FRAMES_INDEX}:2" in capsys.readouterr().err


def test_replay_cli_replays_a_truncated_tlog_up_to_its_cut(copy_of, capsys):
    tlog = copy_of / TLOG
    data = tlog.read_bytes()
    tlog.write_bytes(data[:len(data) // 2 + 7])  # cut in the middle of a message
    assert cli_main(["replay", str(copy_of)]) == 0
    assert "mapped" in capsys.readouterr().out
    tlog.write_bytes(data[:100] + b"garbage" + data[100:])
    assert cli_main(["replay", str(copy_of)]) == 2
    assert "no MAVLink frame" in capsys.readouterr().err


def test_record_refuses_a_folder_that_holds_a_recording(copy_of, tmp_path, capsys):
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{free_port()}\n"
                      "camera:\n  source: none\n")
    assert cli_main(["record", "--config", str(config), "--out", str(copy_of),
                     "--duration-s", "0.3"]) == 2
    assert "already holds a recording" in capsys.readouterr().err
    fresh = tmp_path / "fresh"
    assert cli_main(["record", "--config", str(config), "--out", str(fresh),
                     "--duration-s", "0.3"]) == 0
    assert (fresh / TLOG).exists()  # MAVLink only: no camera
    assert build_parser().parse_args(["run", "--record", str(fresh)]).record == fresh


def test_a_recording_stands_in_for_the_camera_in_the_live_worker(flight):
    config = dataclasses.replace(flight.config, camera=dataclasses.replace(
        flight.config.camera, source="replay", replay_path=str(flight.folder)))
    clock = Clock()
    process = PerceptionProcess(config, clock)
    process.start()
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end:
            # A vehicle hovering 1.5 m up, stamped on our clock like the MAVLink side does.
            process.ring.write(PoseSample(clock.now(), (0.0, 0.0, -1.5), 0.0, 0.0, 0.0))
            report = process.poll()
            if report is not None and report.stats["inserted"] >= 15:
                break
            time.sleep(1 / 30)
    finally:
        process.stop()
    stats = process.latest.stats if process.latest else None
    assert stats is not None and stats["inserted"] >= 15, stats
    assert stats["dropped_no_pose"] <= 2, stats  # restamped frames meet the live poses
