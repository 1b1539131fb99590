"""The perception process: camera -> filters -> OctoMap, beside the MAVLink process.

OctoMap's insert and OMPL's solve hold the GIL, so perception gets its own process: the
MAVLink loop never waits for a frame. Poses come in through the shared-memory PoseRing; map
snapshots and statistics go out through a small queue, newest first and dropped when the
reader is slow, never queued without bound.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import queue
import time
from dataclasses import asdict, dataclass

import cv2

from avoidd.clock import Clock
from avoidd.config import Config
from avoidd.mapping.snapshot import MapSnapshot
from avoidd.perception.pipeline import PerceptionPipeline, PerceptionStats
from avoidd.perception.pose_ring import PoseRing
from avoidd.perception.settings import filter_settings, map_settings, mount
from avoidd.perception.sources import make_source
from avoidd.sensing.frame import DepthFrame

log = logging.getLogger(__name__)

_READ_TIMEOUT_S = 0.05


@dataclass(frozen=True)
class PerceptionReport:
    """What the worker tells the daemon, `snapshot_rate_hz` times a second."""

    t_s: float
    stats: dict
    source: dict
    snapshot: MapSnapshot


class _Pending:
    """The newest frame, held until the pose stream has caught up with its timestamp."""

    def __init__(self, pipeline: PerceptionPipeline, tolerance_s: float) -> None:
        self.pipeline = pipeline
        self.tolerance_s = tolerance_s
        self.frame: DepthFrame | None = None

    def offer(self, frame: DepthFrame | None, now: float) -> None:
        if frame is not None:
            if self.frame is not None:
                self.pipeline.process(self.frame)  # superseded: place it with what we have
            self.frame = frame
        if self.frame is None:
            return
        newest = self.pipeline.poses.newest_s
        caught_up = newest is not None and newest >= self.frame.t_s
        if caught_up or now - self.frame.t_s > 3 * self.tolerance_s:
            self.pipeline.process(self.frame)
            self.frame = None


def worker_main(config: Config, ring: PoseRing, reports: mp.Queue, stop, clock: Clock,
                log_level: str = "INFO") -> None:
    logging.basicConfig(level=log_level, format="%(asctime)s %(levelname)s perception: "
                                                "%(message)s")
    # One core's worth of work: OpenCV's and OpenBLAS's thread pools only fight the MAVLink
    # process for the other core (OpenBLAS is limited through the environment at spawn).
    cv2.setNumThreads(1)
    pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                  mount(config.camera), config.perception.pose_tolerance_s)
    source = make_source(config, ring, clock)
    if source is not None:
        source.open()
    period = 1.0 / config.map.snapshot_rate_hz
    next_report = clock.now()
    pending = _Pending(pipeline, config.perception.pose_tolerance_s)
    try:
        while not stop.is_set():
            for sample in ring.read_new():
                pipeline.add_pose(sample)
            frame = source.read(_READ_TIMEOUT_S) if source is not None else None
            if source is None:
                time.sleep(_READ_TIMEOUT_S)
            now = clock.now()
            pending.offer(frame, now)
            if now >= next_report:
                next_report = max(next_report + period, now)
                _report(reports, pipeline, source, now)
    finally:
        if source is not None:
            source.close()


def _report(reports: mp.Queue, pipeline: PerceptionPipeline, source, now: float) -> None:
    stats: PerceptionStats = pipeline.stats
    report = PerceptionReport(
        now,
        {k: v for k, v in asdict(stats).items() if k != "total_ms"},
        asdict(source.stats) if source is not None else {},
        pipeline.map.snapshot(now),
    )
    # The daemon reads only the newest; a full queue means it is behind, so drop this one.
    with contextlib.suppress(queue.Full):
        reports.put_nowait(report)


class PerceptionProcess:
    """The daemon's handle on the worker: start, newest report, stop."""

    def __init__(self, config: Config, clock: Clock, log_level: str = "INFO") -> None:
        ctx = mp.get_context("spawn")
        self.ring = PoseRing(ctx=ctx)
        self._reports: mp.Queue = ctx.Queue(maxsize=4)
        self._stop = ctx.Event()
        self._proc = ctx.Process(target=worker_main, name="avoidd-perception", daemon=True,
                                 args=(config, self.ring, self._reports, self._stop, clock,
                                       log_level))
        self.latest: PerceptionReport | None = None

    def start(self) -> None:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # inherited by the spawned worker
        self._proc.start()

    @property
    def alive(self) -> bool:
        return self._proc.is_alive()

    def poll(self) -> PerceptionReport | None:
        """The newest report since the last call, without blocking."""
        newest = None
        while True:
            try:
                newest = self._reports.get_nowait()
            except queue.Empty:
                break
        if newest is not None:
            self.latest = newest
        return newest

    def stop(self, timeout_s: float = 3.0) -> None:
        self._stop.set()
        self._proc.join(timeout_s)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(1.0)
