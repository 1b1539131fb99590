"""`avoidd record`'s tlog as a user sends it: mavlogdump (pymavlink's mavutil) reads it, the
flight's date is today's, and it holds what avoidd sent (setpoints, HEARTBEAT) beside what
it received; read back on our clock, only what it received feeds the replay."""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from avoidd.app import Daemon
from avoidd.clock import Clock
from avoidd.compat import TaskGroup
from avoidd.config import default_config
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.transport import make_link
from avoidd.mission.wpl import read_wpl
from avoidd.sensing.recording import TLOG, read_tlog, source_of
from avoidd.sim.gcs import GroundStation
from avoidd.sim.in_memory import blind_config
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.server import serve
from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]
OWN = 196


async def _record_a_takeoff(folder: Path | None, flights: str | None = None) -> GroundStation:
    """The simulator, the daemon recording into `folder` (with `flights`, its flight logs
    there) and a ground station over loopback UDP: upload, GUIDED, arm, a few seconds of
    avoidd flying, SIGTERM's path."""
    clock = Clock()
    daemon_port, gcs_port = free_port(), free_port()
    config = default_config()
    recording = dataclasses.replace(config.recording, flight_logs=flights is not None,
                                    folder=flights or config.recording.folder)
    config = blind_config(dataclasses.replace(
        config, link=dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{daemon_port}"),
        camera=dataclasses.replace(config.camera, source="none"), recording=recording))
    daemon = Daemon(config, clock=clock, notifier=Notifier(None), record_dir=folder)
    gcs_link = make_link(f"udpin:127.0.0.1:{gcs_port}")
    await gcs_link.open()
    gcs = GroundStation(now=clock.now())
    ready, stop = asyncio.Event(), asyncio.Event()

    async def pump() -> None:
        while True:
            with_data = asyncio.create_task(gcs_link.recv())
            done, _ = await asyncio.wait({with_data}, timeout=0.05)
            if done:
                gcs.receive(with_data.result(), clock.now())
                gcs_link.confirm()  # only the simulator sends here: it is our peer
            else:
                with_data.cancel()
            gcs_link.send(gcs.poll(clock.now()))

    async def until(done, timeout_s: float) -> None:
        end = clock.now() + timeout_s
        while not done():
            assert clock.now() < end, "timed out"
            await asyncio.sleep(0.05)

    async with TaskGroup() as tg:
        sim = tg.create_task(serve(SimOptions(ekf_ready_s=1.0), tcp_port=None,
                                   udp_out=[("127.0.0.1", daemon_port),
                                            ("127.0.0.1", gcs_port)],
                                   ready=ready, stop=stop))
        await ready.wait()
        flying = tg.create_task(daemon.run())
        pumping = tg.create_task(pump())
        await until(lambda: gcs.vehicle_mode is not None, 10)
        gcs.upload_mission(read_wpl(ROOT / "missions" / "demo.waypoints"), clock.now())
        await until(lambda: gcs.upload_state != "in_progress", 30)
        gcs.set_mode(CopterMode.GUIDED, clock.now())
        await until(lambda: gcs.vehicle_mode == CopterMode.GUIDED, 10)
        end = clock.now() + 30
        while not gcs.vehicle_armed:
            assert clock.now() < end, "the vehicle would not arm"
            gcs.arm(clock.now())
            await asyncio.sleep(0.5)
        await asyncio.sleep(3.0)
        daemon.stop_requested.set()
        await flying
        stop.set()
        await sim
        pumping.cancel()
    await gcs_link.close()
    return gcs


def test_the_tlog_has_the_wall_clock_date_and_both_directions(tmp_path):
    folder = tmp_path / "rec"
    started = time.time()
    asyncio.run(_record_a_takeoff(folder))
    ended = time.time()

    log = mavutil.mavlink_connection(str(folder / TLOG))
    ours, theirs = [], []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        assert started - 1 <= msg._timestamp <= ended + 1, msg._timestamp
        (ours if msg.get_srcComponent() == OWN else theirs).append(msg)
    assert time.gmtime(ours[0]._timestamp).tm_year >= 2026
    sent = {m.get_type() for m in ours}
    assert {"HEARTBEAT", "SET_POSITION_TARGET_LOCAL_NED"} <= sent, sent
    assert {"HEARTBEAT", "LOCAL_POSITION_NED"} <= {m.get_type() for m in theirs}

    # On our clock, received only by default (the replay's input), both with sent=True.
    received = list(read_tlog(folder))
    both = list(read_tlog(folder, sent=True))
    assert len(received) == len(theirs) and len(both) == len(ours) + len(theirs)
    assert all(source_of(frame)[1] != OWN for _, frame in received)
    assert abs(received[0][0] - (theirs[0]._timestamp - (time.time() - Clock().now()))) < 0.5


def test_the_service_logs_the_flight_by_itself_into_its_folder(tmp_path):
    flights = tmp_path / "flights"
    asyncio.run(_record_a_takeoff(None, str(flights)))
    (tlog,) = flights.iterdir()  # stopped while armed: the flight log ends with the daemon
    log = mavutil.mavlink_connection(str(tlog))
    sent = set()
    while (msg := log.recv_match()) is not None:
        if msg.get_srcComponent() == OWN:
            sent.add(msg.get_type())
    assert {"HEARTBEAT", "SET_POSITION_TARGET_LOCAL_NED"} <= sent, sent


def test_a_flight_log_folder_it_cannot_write_is_said_once_and_it_still_flies(tmp_path, caplog):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with caplog.at_level(logging.WARNING, logger="avoidd"):
        gcs = asyncio.run(_record_a_takeoff(None, str(blocker / "flights")))
    said = [r.getMessage() for r in caplog.records if "flight log" in r.getMessage()]
    assert said == [f"recording.folder: cannot write flight logs into {blocker / 'flights'} "
                    "(Not a directory): flight logs are off until avoidd restarts"]
    position = gcs.local_position
    assert gcs.vehicle_armed and position is not None and -position[2] > 0.5, position
