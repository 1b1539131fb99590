"""Depth frames out of the simulator: a UNIX stream socket that fans frames out to clients.

Each client gets whole frames in avoidd.sensing.wire's format. A client that reads too
slowly loses frames (counted per client) instead of making the simulator queue them without
bound or wait for it: the daemon wants the newest frame, never a backlog of old ones.

Rendering is done by a ThreadRenderer (in this process) or a ProcessRenderer (a child
process: open3d holds the GIL while casting rays, which would stall the simulator's loop).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
import os
import socket
import stat
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from avoidd.child_process import die_with_parent
from avoidd.geometry import Pose
from avoidd.sensing.wire import FrameHeader, pack_frame
from avoidd.sim.depth_camera import CameraModel, render
from avoidd.sim.world import World
from avoidd.sim.world_file import WorldSpec

log = logging.getLogger(__name__)
MAX_BACKLOG_FRAMES = 2  # unsent frames a client may have queued before it loses new ones


@dataclass
class ClientStats:
    sent: int = 0
    dropped: int = 0


@dataclass
class _Client:
    writer: asyncio.StreamWriter
    stats: ClientStats = field(default_factory=ClientStats)


class CameraServer:
    """Listens on `path`; `publish(frame)` never blocks, whatever the clients do."""

    def __init__(self, path: str, max_backlog_frames: int = MAX_BACKLOG_FRAMES) -> None:
        self.path = str(path)
        self.max_backlog_frames = max_backlog_frames
        self._server: asyncio.AbstractServer | None = None
        self._clients: list[_Client] = []
        self._handlers: set[asyncio.Task] = set()
        self._inode: int | None = None
        self.frames_published = 0
        self.dropped = 0  # frame copies not sent, summed over clients
        self.disconnected: list[ClientStats] = []

    async def start(self) -> None:
        """Bind the socket; a stale socket file from a dead run is removed, a live one or a
        file that is not a socket raises OSError."""
        _remove_stale_socket(self.path)
        self._server = await asyncio.start_unix_server(self._on_client, self.path)
        self._inode = os.stat(self.path).st_ino
        log.info("camera: serving depth frames on %s", self.path)

    @property
    def clients(self) -> list[ClientStats]:
        return [c.stats for c in self._clients]

    def publish(self, frame: bytes) -> None:
        """Queue one packed frame to every client that is keeping up."""
        self.frames_published += 1
        for client in list(self._clients):
            writer = client.writer
            if writer.is_closing():
                continue
            if writer.transport.get_write_buffer_size() >= self.max_backlog_frames * len(frame):
                client.stats.dropped += 1
                self.dropped += 1
                continue
            writer.write(frame)
            client.stats.sent += 1

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for client in list(self._clients):
            client.writer.close()
        if self._handlers:  # they end on the EOF of the closed connections
            await asyncio.wait(self._handlers, timeout=1.0)
        if self._server is not None:
            with contextlib.suppress(Exception):
                await self._server.wait_closed()
            self._server = None
        with contextlib.suppress(OSError):
            if self._inode is not None and os.stat(self.path).st_ino == self._inode:
                os.unlink(self.path)

    async def _on_client(self, reader: asyncio.StreamReader,
                         writer: asyncio.StreamWriter) -> None:
        client = _Client(writer)
        self._clients.append(client)
        task = asyncio.current_task()
        if task is not None:
            self._handlers.add(task)
        log.info("camera: client connected (%d)", len(self._clients))
        try:
            while await reader.read(4096):
                pass  # clients have nothing to say; reading notices when they leave
        except ConnectionError:
            pass
        finally:
            self._handlers.discard(task)
            self._clients.remove(client)
            self.disconnected.append(client.stats)
            writer.close()
            log.info("camera: client left after %d frames (%d dropped)", client.stats.sent,
                     client.stats.dropped)


def _remove_stale_socket(path: str) -> None:
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(mode):
        raise OSError(f"{path}: exists and is not a socket; not removing it")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(path)
    except (ConnectionRefusedError, FileNotFoundError):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # left behind by a run that died: nobody is listening
        return
    finally:
        probe.close()
    raise OSError(f"{path}: another camera server is listening there")


@dataclass
class PublisherStats:
    frames: int = 0
    skipped: int = 0  # frame times that passed while rendering was behind
    render_s: float = 0.0  # total wall time waiting for renders, for the mean per frame

    @property
    def mean_render_ms(self) -> float:
        return 1000.0 * self.render_s / self.frames if self.frames else 0.0


class ThreadRenderer:
    """Renders in a worker thread of this process.

    open3d holds the GIL while it casts rays, so the event loop stalls for the whole cast
    (measured 20-50 ms at 640x480): fine for tests and tools, not for a simulator whose
    telemetry must keep flowing. Use ProcessRenderer there.
    """

    def __init__(self, world: World, model: CameraModel) -> None:
        self.world = world
        self.model = model
        self.rng = model.rng()

    async def start(self) -> None:
        """Nothing to prepare."""

    async def render(self, t_s: float, camera_pose_world: Pose) -> np.ndarray:
        return await asyncio.to_thread(render, self.model, self.world, t_s, camera_pose_world,
                                       self.rng)

    async def close(self) -> None:
        """Nothing to release."""


_worker: dict = {}


def _worker_start(spec: WorldSpec, model: CameraModel) -> None:
    die_with_parent()  # a killed simulator or camera leaves no renderer behind
    os.nice(5)  # when CPU is short, the vehicle's loop (and the daemon) win; frames skip
    _worker.update(world=World(spec), model=model, rng=model.rng())


def _worker_render(t_s: float, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    return render(_worker["model"], _worker["world"], t_s, Pose(rotation, translation),
                  _worker["rng"])


class ProcessRenderer:
    """Renders in one spawned child process, so ray casting never holds this process's GIL.

    The child rebuilds the world from its spec (spawned, not forked: forking a process that
    runs open3d's thread pools can deadlock). One worker renders the frames in order, so the
    noise is reproducible from the model's seed.
    """

    def __init__(self, world: World, model: CameraModel) -> None:
        self.world = world
        self.model = model
        self._pool: ProcessPoolExecutor | None = None

    async def start(self) -> None:
        """Spawn the worker and render one frame, so the start-up cost (about a second of
        imports and scene building) is paid before the first frame is due."""
        self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_worker_start,
                                         initargs=(self.world.spec, self.model))
        await self.render(0.0, Pose.identity())

    async def render(self, t_s: float, camera_pose_world: Pose) -> np.ndarray:
        if self._pool is None:
            raise RuntimeError("ProcessRenderer.start() was not awaited")
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._pool, _worker_render, t_s,
                                          camera_pose_world.rotation,
                                          camera_pose_world.translation)

    async def close(self) -> None:
        if self._pool is not None:
            pool, self._pool = self._pool, None
            await asyncio.to_thread(pool.shutdown, True, cancel_futures=True)


Renderer = ThreadRenderer | ProcessRenderer


class FramePublisher:
    """Renders, stamps and numbers frames, then hands them to a CameraServer."""

    def __init__(self, server: CameraServer, renderer: Renderer) -> None:
        self.server = server
        self.renderer = renderer
        self.model = renderer.model
        self.seq = 0
        self.stats = PublisherStats()

    @property
    def has_clients(self) -> bool:
        return bool(self.server.clients)

    async def publish(self, t_boot_us: int, camera_pose_world: Pose) -> None:
        """One frame of the world at `t_boot_us` (since boot) seen from `camera_pose_world`."""
        start = time.perf_counter()
        depth = await self.renderer.render(t_boot_us / 1e6, camera_pose_world)
        self.stats.render_s += time.perf_counter() - start
        m = self.model
        header = FrameHeader(self.seq, int(t_boot_us), m.width, m.height, m.fx, m.fy, m.cx,
                             m.cy, m.depth_scale_m)
        self.server.publish(pack_frame(header, depth))
        self.seq += 1
        self.stats.frames += 1
