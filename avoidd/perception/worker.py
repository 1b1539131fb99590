"""The perception process: camera -> filters -> OctoMap, beside the MAVLink process.

The rules (what is mapped when, how often a report goes out, the backstop's rate, a frozen
camera) are PerceptionCore's (avoidd.perception.core), which the in-memory simulator drives
too; this module is the I/O around it. OctoMap's insert and OMPL's solve hold the GIL, so
perception gets its own process: the MAVLink loop never waits for a frame. Poses come in
through the shared-memory PoseRing; map snapshots and statistics go out through a small
queue, newest first and dropped when the reader is slow, never queued without bound. The
backstop's OBSTACLE_DISTANCE sectors go out through a second one as each frame comes,
before it is mapped. With `record_dir` (`avoidd record`), every frame read is also written
there, the frame half of the recording. With the live view on, a decimated PNG of a frame
(at the view's rate) and the occupied voxels nearest the vehicle (at half of it, from a
report's map) go out through two more queues, dropped when the daemon is slow: the view's
costliest work is done here, not in the setpoint loop's process.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing as mp
import os
import queue
import time
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np

from avoidd.child_process import die_with_parent, drain, stop_child
from avoidd.clock import Clock
from avoidd.config import Config
from avoidd.log_setup import setup_logging
from avoidd.perception.backstop import ObstacleSectors
from avoidd.perception.core import IDLE_POLL_S, PerceptionCore, PerceptionReport
from avoidd.perception.pose_ring import PoseRing
from avoidd.perception.sources import make_source
from avoidd.sensing.frame import DepthFrame
from avoidd.sensing.recording import FrameWriter, RecordingError
from avoidd.view.depth import DepthPreview, depth_preview
from avoidd.view.voxels import NearVoxels, near_voxels

__all__ = ["PerceptionProcess", "PerceptionReport", "worker_main"]

log = logging.getLogger(__name__)


def worker_main(config: Config, ring: PoseRing, reports: mp.Queue, stop, clock: Clock,
                log_level: str = "INFO", record_dir: Path | None = None,
                sectors: mp.Queue | None = None, camera=None,
                previews: mp.Queue | None = None, voxels: mp.Queue | None = None) -> None:
    """The worker's loop around PerceptionCore: read a frame, feed the core, push what comes
    out. `camera` (two shared doubles, NaN for none) gets each frame's arrival and since
    when frames repeat, for the daemon's health check to read at once: through the reports
    they would arrive a report period late."""
    die_with_parent()
    setup_logging(log_level, "perception")
    # One core's worth of work: OpenCV's and OpenBLAS's thread pools only fight the MAVLink
    # process for the other core (OpenBLAS is limited through the environment at spawn).
    cv2.setNumThreads(1)
    core = PerceptionCore.from_config(config, backstop=sectors is not None)
    source = make_source(config, ring, clock)
    if source is not None:
        source.open()
    recorder = _open_recorder(record_dir) if source is not None else None
    preview_period_s = 1.0 / config.view.rate_hz
    next_preview_s = next_voxels_s = -math.inf
    try:
        parent = os.getppid()
        while not stop.is_set():
            if os.getppid() != parent:
                log.warning("the daemon is gone: perception stops")
                break
            frame = source.read(IDLE_POLL_S) if source is not None else None
            if source is None:
                time.sleep(IDLE_POLL_S)
            # Poses after the (blocking) read: the freshest ones decide whether a frame waits.
            for sample in ring.read_new():
                core.add_pose(sample)
            now = clock.now()
            if frame is not None:
                news = core.add_frame(frame, now)
                if sectors is not None and news.sectors is not None:
                    with contextlib.suppress(queue.Full):
                        sectors.put_nowait(news.sectors)
                if camera is not None:
                    camera[0].value = news.frame_t_s
                    since = news.frozen_since_s
                    camera[1].value = math.nan if since is None else since
                if recorder is not None:
                    recorder = _record(recorder, frame)
                if previews is not None and now >= next_preview_s:
                    next_preview_s = now + preview_period_s
                    with contextlib.suppress(queue.Full):
                        previews.put_nowait(depth_preview(
                            frame, config.view.image_width_px, config.perception.max_depth_m))
            report = core.poll(now)
            if report is not None:
                if source is not None:
                    report = replace(report, source=asdict(source.stats))
                # The daemon reads only the newest; a full queue means it is behind: drop.
                with contextlib.suppress(queue.Full):
                    reports.put_nowait(report)
                if voxels is not None and now >= next_voxels_s:
                    next_voxels_s = now + 2.0 * preview_period_s
                    _send_voxels(voxels, core, report, config)
    finally:
        if source is not None:
            source.close()
        if recorder is not None:
            with contextlib.suppress(OSError):
                recorder.close()


def _send_voxels(out: mp.Queue, core: PerceptionCore, report: PerceptionReport,
                 config: Config) -> None:
    """The voxels nearest the newest pose, from the report's map, for the live view."""
    poses = core.pipeline.poses
    newest = poses.newest_s
    pose = None if newest is None else poses.at(newest, config.perception.pose_tolerance_s)
    if pose is None:
        return
    centres = near_voxels(report.map, tuple(pose.translation), config.view.voxel_radius_m,
                          config.view.max_voxels)
    with contextlib.suppress(queue.Full):
        out.put_nowait(NearVoxels(report.t_s, centres.astype(np.float32)))


def _open_recorder(record_dir: Path | None) -> FrameWriter | None:
    """The frame half of `--record`; a folder that cannot be written costs the recording only."""
    if record_dir is None:
        return None
    try:
        return FrameWriter(record_dir)
    except RecordingError as err:
        log.error("not recording frames: %s", err)
        return None


def _record(recorder: FrameWriter, frame: DepthFrame) -> FrameWriter | None:
    """Write one frame; the first error is logged and ends the recording, not perception."""
    try:
        recorder.add(frame)
    except (OSError, RecordingError) as err:
        log.error("recording stopped, perception goes on: %s", err)
        with contextlib.suppress(OSError):
            recorder.close()
        return None
    return recorder


class PerceptionProcess:
    """The daemon's handle on the worker: start, newest report, stop."""

    def __init__(self, config: Config, clock: Clock, log_level: str = "INFO",
                 record_dir: Path | None = None) -> None:
        ctx = mp.get_context("spawn")
        self.ring = PoseRing(ctx=ctx)
        self._reports: mp.Queue = ctx.Queue(maxsize=4)
        self._sectors: mp.Queue = ctx.Queue(maxsize=8)
        view = config.view.enabled
        self._previews: mp.Queue | None = ctx.Queue(maxsize=2) if view else None
        self._voxels: mp.Queue | None = ctx.Queue(maxsize=2) if view else None
        self._stop = ctx.Event()
        self._camera = (ctx.Value("d", math.nan, lock=False),
                        ctx.Value("d", math.nan, lock=False))
        self._proc = ctx.Process(target=worker_main, name="avoidd-perception", daemon=True,
                                 args=(config, self.ring, self._reports, self._stop, clock,
                                       log_level, record_dir, self._sectors, self._camera,
                                       self._previews, self._voxels))
        self.latest: PerceptionReport | None = None
        self.latest_sectors: ObstacleSectors | None = None
        self.latest_preview: DepthPreview | None = None
        self.latest_voxels: NearVoxels | None = None

    def start(self) -> None:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # inherited by the spawned worker
        self._proc.start()

    @property
    def alive(self) -> bool:
        return self._proc.is_alive()

    @property
    def frame_t_s(self) -> float | None:
        """When the newest depth frame arrived (None: none yet)."""
        t = self._camera[0].value
        return None if math.isnan(t) else t

    @property
    def frozen_since_s(self) -> float | None:
        """Since when frames repeat unchanged (None: they do not)."""
        t = self._camera[1].value
        return None if math.isnan(t) else t

    def poll(self) -> PerceptionReport | None:
        """The newest report since the last call, without blocking."""
        reports = drain(self._reports)
        newest = reports[-1] if reports else None
        if newest is not None:
            self.latest = newest
        return newest

    def poll_sectors(self) -> ObstacleSectors | None:
        """The newest backstop sectors since the last call, without blocking: send each
        once (`.message()`); old ones are dropped, ArduPilot keeps only the latest anyway."""
        items = drain(self._sectors)
        if items:
            self.latest_sectors = items[-1]
        return items[-1] if items else None

    def poll_preview(self) -> DepthPreview | None:
        """The newest depth preview for the live view (None without the view), kept as
        `latest_preview`; without blocking."""
        if self._previews is not None:
            items = drain(self._previews)
            if items:
                self.latest_preview = items[-1]
        return self.latest_preview

    def poll_voxels(self) -> NearVoxels | None:
        """The newest voxels for the live view (None without the view), kept as
        `latest_voxels`; without blocking."""
        if self._voxels is not None:
            items = drain(self._voxels)
            if items:
                self.latest_voxels = items[-1]
        return self.latest_voxels

    def stop(self, timeout_s: float = 3.0) -> None:
        stop_child(self._proc, self._stop, timeout_s)
