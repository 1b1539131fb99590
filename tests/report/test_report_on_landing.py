"""The daemon writes the flight report itself when the vehicle lands: `avoidd run --record`
against the simulator over UDP flies a take-off, 2 m north and a landing, and report.html
appears in the recording folder without anyone asking."""

from __future__ import annotations

import asyncio
import dataclasses
import time
from pathlib import Path

import pytest

from avoidd.app import Daemon
from avoidd.config import default_config
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.transport import make_link
from avoidd.report.events import read_events
from avoidd.report.main import REPORT
from avoidd.sim.gcs import GroundStation
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.server import serve
from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.realtime

LAT, LON = 45.0628, 7.6590
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION = [
    MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                x=round(LAT * 1e7), y=round(LON * 1e7), z=240.0),
    MissionItem(1, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=1.0),
    MissionItem(2, REL, mavlink.MAV_CMD_NAV_WAYPOINT, x=round((LAT + 2.0 / 111195) * 1e7),
                y=round(LON * 1e7), z=1.0),
    MissionItem(3, REL, mavlink.MAV_CMD_NAV_LAND),
]


async def _wait(done, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > end:
            raise TimeoutError(f"no {what} within {timeout_s} s")
        await asyncio.sleep(0.05)


def test_the_report_is_written_when_the_vehicle_lands(tmp_path: Path):
    port, gcs_port = free_port(), free_port()
    base = default_config()
    config = dataclasses.replace(
        base, link=dataclasses.replace(base.link, url=f"udpin:127.0.0.1:{port}"),
        camera=dataclasses.replace(base.camera, source="none"),
        planning=dataclasses.replace(base.planning, planner="straight_line"),
        recording=dataclasses.replace(base.recording, flight_logs=False))
    folder = tmp_path / "recording"

    async def scenario() -> None:
        ready, stop = asyncio.Event(), asyncio.Event()
        sim = asyncio.create_task(serve(
            SimOptions(ekf_ready_s=0.5), tcp_port=None, ready=ready, stop=stop,
            udp_out=[("127.0.0.1", port), ("127.0.0.1", gcs_port)]))
        await ready.wait()
        daemon = Daemon(config, notifier=Notifier(None), record_dir=folder)
        run = asyncio.create_task(daemon.run())
        link = make_link(f"udpin:127.0.0.1:{gcs_port}")
        await link.open()
        gcs = GroundStation(now=time.monotonic())

        async def pump_in() -> None:
            while True:
                gcs.receive(await link.recv(), time.monotonic())
                link.confirm()

        async def pump_out() -> None:
            while True:
                link.send(gcs.poll(time.monotonic()))
                await asyncio.sleep(0.02)

        pumps = [asyncio.create_task(pump_in()), asyncio.create_task(pump_out())]
        try:
            await _wait(lambda: gcs.vehicle_mode is not None, 10, "vehicle heartbeat")
            gcs.upload_mission(MISSION, time.monotonic())
            await _wait(lambda: gcs.upload_state == "accepted", 10, "mission upload")
            gcs.set_mode(CopterMode.GUIDED, time.monotonic())
            await _wait(lambda: gcs.vehicle_mode == CopterMode.GUIDED, 10, "GUIDED")
            end = time.monotonic() + 15
            while not gcs.vehicle_armed:
                assert time.monotonic() < end, "the vehicle would not arm"
                gcs.arm(time.monotonic())
                await asyncio.sleep(0.3)
            assert not (folder / REPORT).exists()
            await _wait(lambda: not gcs.vehicle_armed, 40, "landing")
            await _wait(lambda: (folder / REPORT).exists(), 60, "report after landing")
            assert daemon.report_process is not None
            await asyncio.to_thread(daemon.report_process.wait, 10)
            assert daemon.report_process.returncode == 0
        finally:
            daemon.stop_requested.set()
            await run
            for pump in pumps:
                pump.cancel()
            await link.close()
            stop.set()
            await sim

    asyncio.run(scenario())
    page = (folder / REPORT).read_text()
    assert 'id="mission"' in page and "avoidd: item 2 reached" in page
    assert any(e["kind"] == "path" for e in read_events(folder))
