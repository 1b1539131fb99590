"""The whole live path: the simulator's camera socket, TIMESYNC-stamped poses over MAVLink,
the perception worker process and its map reports, as `avoidd run` does it."""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np
import pytest
from perception_rig import WALL_3M, world_from_yaml

from avoidd.app import Daemon
from avoidd.config import default_config
from avoidd.geometry import camera_mount
from avoidd.mapping.snapshot import snapshot_occupied_centres
from avoidd.sim.camera_task import CameraSetup
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.server import serve
from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.realtime


def test_the_daemon_maps_the_simulated_camera_through_its_worker(tmp_path):
    port = free_port()
    sock_path = str(tmp_path / "camera.sock")
    camera = CameraSetup(world_from_yaml(WALL_3M, tmp_path), CameraModel(seed=3),
                         camera_mount((0.10, 0.0, -0.10)), sock_path)
    config = default_config()
    config = dataclasses.replace(
        config, link=dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{port}"),
        camera=dataclasses.replace(config.camera, source="sim", sim_socket=sock_path))

    async def scenario():
        ready, stop = asyncio.Event(), asyncio.Event()
        sim = asyncio.create_task(serve(SimOptions(ekf_ready_s=0.5), tcp_port=None,
                                        udp_out=[("127.0.0.1", port)], camera=camera,
                                        ready=ready, stop=stop))
        await ready.wait()
        daemon = Daemon(config, notifier=Notifier(None))
        run = asyncio.create_task(daemon.run())
        try:
            for _ in range(300):  # up to 15 s for the worker and renderer to come up
                await asyncio.sleep(0.05)
                report = daemon.perception.latest
                if report is not None and report.stats["inserted"] >= 20:
                    break
            return daemon.perception.latest
        finally:
            daemon.stop_requested.set()
            await run
            stop.set()
            await sim

    report = asyncio.run(scenario())
    assert report is not None, "no perception report arrived"
    assert report.stats["inserted"] >= 20, report.stats
    # Frames that arrived before the first TIMESYNC reply carry arrival stamps; after it,
    # every frame is placed with the mapping.
    assert report.source["frames"] - report.source["unsynced"] >= 20, report.source
    centres = snapshot_occupied_centres(report.snapshot)
    assert len(centres) > 100
    ahead = centres[np.abs(centres[:, 1]) < 1.0]
    # Voxel centres sit on the 0.1 m grid; 0.15 admits one voxel either side of the face.
    assert np.all(np.abs(ahead[:, 0] - 3.0) <= 0.15 + 1e-6), np.unique(ahead[:, 0])
