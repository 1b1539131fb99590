"""The simulated depth camera for another simulator's vehicle (e.g. ArduPilot SITL).

The pose comes from what the autopilot reports, LOCAL_POSITION_NED and ATTITUDE, and frames
are due at k / fps of the autopilot's own clock (time_boot_ms), so SITL's speed-up is
followed without any clock mapping. A frame is rendered once both streams have reported past
its time, with the pose interpolated between the samples around it, and is stamped with that
time: the same wire format and clock as the built-in simulator's camera.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque

import numpy as np

from avoidd.geometry import Pose
from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.transport import Link, make_link
from avoidd.sim.camera_server import (
    CameraServer,
    FramePublisher,
    ProcessRenderer,
    PublisherStats,
    ThreadRenderer,
)
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.shaping import wrap_pi
from avoidd.sim.stream_requests import (
    HEARTBEAT_EVERY_S,
    StreamRequests,
    camera_heartbeat,
)
from avoidd.sim.world import World

log = logging.getLogger(__name__)
HISTORY_S = 2.0  # pose samples kept for interpolation
RATE_LOG_EVERY_S = 10.0
REBOOT_STEP_BACK_S = 1.0  # time_boot going back more than this: the autopilot restarted
CAMERA_SYSTEM_ID = 1
CAMERA_COMPONENT_ID = mavlink.MAV_COMP_ID_CAMERA


class _Samples:
    """Time-ordered samples of one stream on the autopilot's clock."""

    def __init__(self) -> None:
        self.times: deque[float] = deque()
        self.values: deque[np.ndarray] = deque()

    def add(self, t_s: float, value: np.ndarray) -> None:
        if self.times and t_s <= self.times[-1]:
            return  # a duplicate or a late packet: nothing new
        self.times.append(t_s)
        self.values.append(value)
        while self.times[-1] - self.times[0] > HISTORY_S:
            self.times.popleft()
            self.values.popleft()

    def clear(self) -> None:
        self.times.clear()
        self.values.clear()

    def around(self, t_s: float) -> tuple[np.ndarray, np.ndarray, float]:
        """The samples before and after t_s and the fraction of the way between them."""
        if len(self.times) == 1:
            return self.values[0], self.values[0], 0.0
        times = np.fromiter(self.times, dtype=float, count=len(self.times))
        i = int(np.clip(np.searchsorted(times, t_s), 1, len(times) - 1))
        t0, t1 = times[i - 1], times[i]
        u = float(np.clip((t_s - t0) / (t1 - t0), 0.0, 1.0))
        return self.values[i - 1], self.values[i], u


class ReportedPoses:
    """Sans-I/O: the autopilot's pose reports in, frame times and interpolated poses out."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.source: tuple[int, int] | None = None  # (system, component) we follow
        self._position = _Samples()
        self._attitude = _Samples()
        self._next_k: int | None = None
        self.skipped = 0
        self.reboots = 0
        self.received = {"LOCAL_POSITION_NED": 0, "ATTITUDE": 0}  # from the autopilot

    def observe(self, msg: MAVLinkMessage) -> None:
        """Follow the first autopilot heard: from its HEARTBEAT, since a stock ArduPilot
        streams nothing else until asked, or from a pose report."""
        kind = msg.get_type()
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.source is None and _is_autopilot(msg):
            self.source = source
        if source != self.source or kind not in ("LOCAL_POSITION_NED", "ATTITUDE"):
            return
        self.received[kind] += 1
        t_s = msg.time_boot_ms / 1000.0
        stream = self._position if kind == "LOCAL_POSITION_NED" else self._attitude
        if stream.times and t_s < stream.times[-1] - REBOOT_STEP_BACK_S:
            self._position.clear()
            self._attitude.clear()
            self._next_k = None
            self.reboots += 1
        if kind == "LOCAL_POSITION_NED":
            stream.add(t_s, np.array([msg.x, msg.y, msg.z], dtype=float))
        else:
            stream.add(t_s, np.array([msg.roll, msg.pitch, msg.yaw], dtype=float))

    def due_frame(self) -> tuple[float, Pose] | None:
        """The newest frame time both streams now cover, with the body pose then; earlier
        uncovered frame times are skipped (counted) rather than rendered late."""
        if not self._position.times or not self._attitude.times:
            return None
        covered = min(self._position.times[-1], self._attitude.times[-1])
        if self._next_k is None:
            self._next_k = math.ceil(covered * self.fps - 1e-9)
        if covered + 1e-9 < self._next_k / self.fps:
            return None
        due_k = math.floor(covered * self.fps + 1e-9)
        self.skipped += due_k - self._next_k
        self._next_k = due_k + 1
        t_s = due_k / self.fps
        return t_s, self.body_pose_at(t_s)

    def body_pose_at(self, t_s: float) -> Pose:
        """Body FRD -> world NED at t_s, linear in position and in each Euler angle."""
        p0, p1, u = self._position.around(t_s)
        a0, a1, w = self._attitude.around(t_s)
        position = p0 + u * (p1 - p0)
        roll, pitch, yaw = (a + w * wrap_pi(b - a) for a, b in zip(a0, a1))  # the short way
        return Pose.from_euler(tuple(position), roll, pitch, yaw)


def _is_autopilot(msg: MAVLinkMessage) -> bool:
    if msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
        return False
    if msg.get_type() == "HEARTBEAT":
        return (msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
                and msg.type != mavlink.MAV_TYPE_GCS)
    return msg.get_type() in ("LOCAL_POSITION_NED", "ATTITUDE")


async def run_external_camera(link_url: str, world: World, model: CameraModel, mount: Pose,
                              socket_path: str, stop: asyncio.Event | None = None, *,
                              stream_rate_hz: float | None = 50.0,
                              requests: StreamRequests | None = None,
                              in_process: bool = False) -> PublisherStats:
    """Serve frames of `world` from the pose the autopilot on `link_url` reports.

    It sends a HEARTBEAT every second (so TCP and udpout peers know it) and, when
    `stream_rate_hz` is set, asks the autopilot for ATTITUDE and LOCAL_POSITION_NED at that
    rate (`StreamRequests`: a stock ArduPilot streams neither until asked); `requests`
    replaces the default asker (tests shorten its timeouts). Rendering runs in a child
    process unless `in_process`, as for the built-in camera.
    """
    stop = stop or asyncio.Event()
    if requests is None and stream_rate_hz:
        requests = StreamRequests(stream_rate_hz)
    link = make_link(link_url)
    await link.open()
    codec = Codec(CAMERA_SYSTEM_ID, CAMERA_COMPONENT_ID)
    server = CameraServer(socket_path)
    renderer = (ThreadRenderer if in_process else ProcessRenderer)(world, model)
    poses = ReportedPoses(model.fps)
    news = asyncio.Event()
    receiver = asyncio.create_task(_receive(link, codec, poses, requests, news),
                                   name="camera link")
    heartbeat_s = -math.inf
    rates = PoseRateLog(time.monotonic())
    try:
        await server.start()
        await renderer.start()
        publisher = FramePublisher(server, renderer)
        while not stop.is_set():
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(news.wait(), 0.1)
            news.clear()
            if receiver.done():
                receiver.result()  # the link failed: raise why
            now = time.monotonic()
            if requests is not None:
                out = requests.due(now, poses.source, codec.mav)
                for note in requests.notes:
                    log.info("external camera: %s", note)
                requests.notes.clear()
            elif now - heartbeat_s >= HEARTBEAT_EVERY_S:
                heartbeat_s = now
                out = [camera_heartbeat(codec.mav)]
            else:
                out = []
            for msg in out:
                link.send(codec.encode(msg))
            due = poses.due_frame()
            publisher.stats.skipped = poses.skipped
            line = rates.due(now, poses, publisher.stats.frames, server.dropped)
            if line:
                log.info("external camera: %s", line)
            if due is not None and publisher.has_clients:
                t_s, body = due
                await publisher.publish(round(t_s * 1e6), body.compose(mount))
        return publisher.stats
    finally:
        receiver.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await receiver
        await server.close()
        await renderer.close()
        await link.close()


class PoseRateLog:
    """Every `RATE_LOG_EVERY_S`, how many pose reports came and frames went out: a camera
    that renders only once both streams have passed a frame's time shows here when one of
    them slows down. Frames are those published; the copies a slow client did not get
    (CameraServer's backlog limit) are counted beside them, so a client that reads too
    slowly is told apart from a camera that renders too few."""

    def __init__(self, now: float) -> None:
        self._since = now
        self._last: tuple[int, ...] = (0, 0, 0, 0, 0)

    def due(self, now: float, poses: ReportedPoses, published: int,
            dropped: int = 0) -> str | None:
        span = now - self._since
        if span < RATE_LOG_EVERY_S:
            return None
        counts = (poses.received["LOCAL_POSITION_NED"], poses.received["ATTITUDE"],
                  published, poses.skipped, dropped)
        pos, att, frames, skipped, lost = (b - a for a, b in zip(self._last, counts))
        self._since, self._last = now, counts
        return (f"last {span:.0f} s: LOCAL_POSITION_NED {pos / span:.1f}/s, ATTITUDE "
                f"{att / span:.1f}/s, frames {frames / span:.1f}/s, {skipped} skipped, "
                f"{lost} not sent to slow clients")


async def _receive(link: Link, codec: Codec, poses: ReportedPoses,
                   requests: StreamRequests | None, news: asyncio.Event) -> None:
    """Keep up with the link while a frame renders, so reports never queue up behind it."""
    while True:
        data = await link.recv()
        msgs = codec.decode(data)
        if msgs:
            link.confirm()  # a udpin link answers only a sender of real frames
        now = time.monotonic()
        for msg in msgs:
            poses.observe(msg)
            if requests is not None and (msg.get_srcSystem(),
                                         msg.get_srcComponent()) == poses.source:
                requests.observe(msg, now, CAMERA_COMPONENT_ID)
        news.set()
