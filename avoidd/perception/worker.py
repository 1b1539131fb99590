"""The perception process: camera -> filters -> OctoMap, beside the MAVLink process.

OctoMap's insert and OMPL's solve hold the GIL, so perception gets its own process: the
MAVLink loop never waits for a frame. Poses come in through the shared-memory PoseRing; map
snapshots and statistics go out through a small queue, newest first and dropped when the
reader is slow, never queued without bound. The backstop's OBSTACLE_DISTANCE sectors go out
through a second one, per frame at `backstop.rate_hz`, before the frame is mapped, so neither
the map's rate nor its insert time holds them up. With `record_dir` (`avoidd record`), every
frame read is also written there, the frame half of the recording.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import multiprocessing as mp
import os
import queue
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2

from avoidd.child_process import die_with_parent, drain, stop_child
from avoidd.clock import Clock
from avoidd.config import Config
from avoidd.log_setup import setup_logging
from avoidd.mapping.snapshot import MapExport, MapSnapshot
from avoidd.perception.backstop import ObstacleSectors, sector_stream
from avoidd.perception.pipeline import PendingFrames, PerceptionPipeline, PerceptionStats
from avoidd.perception.pose_ring import PoseRing
from avoidd.perception.sources import make_source
from avoidd.safety.frame_freeze import FrameFreezeDetector
from avoidd.sensing.frame import DepthFrame
from avoidd.sensing.recording import FrameWriter, RecordingError
from avoidd.settings_from_config import (
    filter_settings,
    map_report_rate_hz,
    map_settings,
    mount,
)

log = logging.getLogger(__name__)

_READ_TIMEOUT_S = 0.05


@dataclass(frozen=True)
class PerceptionReport:
    """What the worker tells the daemon, `snapshot_rate_hz` times a second. The map goes as
    a cheap export; `snapshot` converts it (15-35 ms): call it where that may block."""

    t_s: float
    stats: dict
    source: dict
    map: MapExport
    sectors: ObstacleSectors | None = None  # the newest, for logs; send poll_sectors()'s
    frame_t_s: float | None = None  # the newest frame's arrival (health: camera lost)
    frozen_since_s: float | None = None  # frames repeat unchanged since (health: frozen)

    @functools.cached_property
    def snapshot(self) -> MapSnapshot:
        return self.map.snapshot()


def worker_main(config: Config, ring: PoseRing, reports: mp.Queue, stop, clock: Clock,
                log_level: str = "INFO", record_dir: Path | None = None,
                sectors: mp.Queue | None = None, camera=None) -> None:
    """The worker's loop. `camera` (two shared doubles, NaN for none) gets each frame's
    arrival and since when frames repeat, for the daemon's health check to read at once:
    through the reports they would arrive a report period late."""
    die_with_parent()
    setup_logging(log_level, "perception")
    # One core's worth of work: OpenCV's and OpenBLAS's thread pools only fight the MAVLink
    # process for the other core (OpenBLAS is limited through the environment at spawn).
    cv2.setNumThreads(1)
    pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                  mount(config.camera), config.perception.pose_tolerance_s)
    source = make_source(config, ring, clock)
    if source is not None:
        source.open()
    period = 1.0 / map_report_rate_hz(config)
    next_report = clock.now()
    pending = PendingFrames(pipeline, config.perception.pose_wait_s)
    backstop = sector_stream(config, pipeline.mount) if sectors is not None else None
    recorder = _open_recorder(record_dir) if source is not None else None
    freeze = FrameFreezeDetector()
    frame_t_s: float | None = None
    try:
        parent = os.getppid()
        while not stop.is_set():
            if os.getppid() != parent:
                log.warning("the daemon is gone: perception stops")
                break
            frame = source.read(_READ_TIMEOUT_S) if source is not None else None
            if source is None:
                time.sleep(_READ_TIMEOUT_S)
            # Poses after the (blocking) read: the freshest ones decide whether a frame waits.
            for sample in ring.read_new():
                pipeline.add_pose(sample)
            if frame is not None and backstop is not None:
                _send_sectors(sectors, backstop.offer(frame, pipeline.poses))
            if frame is not None and recorder is not None:
                recorder = _record(recorder, frame)
            now = clock.now()
            if frame is not None:
                frame_t_s = now
                freeze.update(frame, now)
                if camera is not None:
                    since = freeze.frozen_since_s
                    camera[0].value = now
                    camera[1].value = math.nan if since is None else since
            pending.offer(frame, now)
            if now >= next_report:
                next_report = max(next_report + period, now)
                _report(reports, pipeline, source, now,
                        backstop.latest if backstop is not None else None,
                        frame_t_s, freeze.frozen_since_s)
    finally:
        if source is not None:
            source.close()
        if recorder is not None:
            with contextlib.suppress(OSError):
                recorder.close()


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


def _send_sectors(sectors: mp.Queue, item: ObstacleSectors | None) -> None:
    if item is not None:
        with contextlib.suppress(queue.Full):
            sectors.put_nowait(item)


def _report(reports: mp.Queue, pipeline: PerceptionPipeline, source, now: float,
            sectors: ObstacleSectors | None = None, frame_t_s: float | None = None,
            frozen_since_s: float | None = None) -> None:
    stats: PerceptionStats = pipeline.stats
    report = PerceptionReport(
        now,
        {k: v for k, v in asdict(stats).items() if k != "total_ms"},
        asdict(source.stats) if source is not None else {},
        pipeline.map.export(now),
        sectors,
        frame_t_s,
        frozen_since_s,
    )
    # The daemon reads only the newest; a full queue means it is behind, so drop this one.
    with contextlib.suppress(queue.Full):
        reports.put_nowait(report)


class PerceptionProcess:
    """The daemon's handle on the worker: start, newest report, stop."""

    def __init__(self, config: Config, clock: Clock, log_level: str = "INFO",
                 record_dir: Path | None = None) -> None:
        ctx = mp.get_context("spawn")
        self.ring = PoseRing(ctx=ctx)
        self._reports: mp.Queue = ctx.Queue(maxsize=4)
        self._sectors: mp.Queue = ctx.Queue(maxsize=8)
        self._stop = ctx.Event()
        self._camera = (ctx.Value("d", math.nan, lock=False),
                        ctx.Value("d", math.nan, lock=False))
        self._proc = ctx.Process(target=worker_main, name="avoidd-perception", daemon=True,
                                 args=(config, self.ring, self._reports, self._stop, clock,
                                       log_level, record_dir, self._sectors, self._camera))
        self.latest: PerceptionReport | None = None
        self.latest_sectors: ObstacleSectors | None = None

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

    def stop(self, timeout_s: float = 3.0) -> None:
        stop_child(self._proc, self._stop, timeout_s)
