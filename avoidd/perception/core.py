"""Perception's rules in one sans-I/O object: poses and frames in, with the times they came;
reports out when due. No sockets, clocks or processes here.

The perception process (avoidd.perception.worker) pumps it from the camera and the PoseRing,
the in-memory simulator (avoidd.sim.onboard) from rendered frames and the daemon's poses on
the simulated clock: the rules the suites fly are the rules that ship. What a frame changes
at once (the backstop's sectors, the camera's health) comes back from `add_frame`, before
the frame is mapped, so neither the map's rate nor its insert time holds it up. `poll(now)`
maps the frames whose poses are in (PendingFrames) and hands out a report every report
period, whether or not a frame was mapped since: the report carries perception's statistics,
which the daemon logs and warns from even when nothing can be mapped.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

from avoidd.clock import SAME_TIME_S
from avoidd.config import Config
from avoidd.gcs_state import CLEARANCE_REACH_M
from avoidd.mapping.clearance import clearance_m
from avoidd.mapping.snapshot import MapExport, MapSnapshot
from avoidd.perception.backstop import ObstacleSectors, SectorStream, sector_stream
from avoidd.perception.pipeline import PendingFrames, PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.safety.frame_freeze import FrameFreezeDetector
from avoidd.sensing.frame import DepthFrame
from avoidd.settings_from_config import filter_settings, map_report_rate_hz, map_settings, mount

# The perception process polls on each frame, and this long after the last poll when none
# comes (its read timeout): waiting frames and reports wait no longer than that.
IDLE_POLL_S = 0.05
# The clearance to the nearest mapped obstacle (for the GCS at 1-2 Hz) is measured this often
# at most: each costs a walk of the map's leaves near the vehicle (1 to 10 ms).
CLEARANCE_PERIOD_S = 0.5


@dataclass(frozen=True)
class PerceptionReport:
    """What perception tells the daemon, `snapshot_rate_hz` times a second. The map goes as
    a cheap export; `snapshot` converts it (15-35 ms): call it where that may block."""

    t_s: float
    stats: dict
    source: dict
    map: MapExport
    sectors: ObstacleSectors | None = None  # the newest, for logs; send add_frame's
    frame_t_s: float | None = None  # the newest frame's arrival (health: camera lost)
    frozen_since_s: float | None = None  # frames repeat unchanged since (health: frozen)
    clearance_m: float | None = None  # to the nearest mapped obstacle (None: no pose yet)

    @functools.cached_property
    def snapshot(self) -> MapSnapshot:
        return self.map.snapshot()


@dataclass(frozen=True)
class FrameNews:
    """What one frame changes at once, to hand on before it is mapped."""

    sectors: ObstacleSectors | None  # the backstop's, when this frame made them due
    frame_t_s: float  # its arrival
    frozen_since_s: float | None  # since when frames repeat unchanged (None: they do not)


class PerceptionCore:
    """Poses and frames in, `poll(now)` out. `now` is the caller's clock: the daemon's in
    the perception process, the simulated one in memory."""

    def __init__(self, pipeline: PerceptionPipeline, pose_wait_s: float,
                 report_period_s: float, backstop: SectorStream | None = None,
                 clearance_band_m: float | None = None) -> None:
        """`clearance_band_m`: obstacles this far above or below the vehicle count in the
        clearance the GCS is told (the config's is the backstop's band); None: all do."""
        if report_period_s <= 0.0:
            raise ValueError(f"report period must be > 0, got {report_period_s}")
        self.pipeline = pipeline
        self.pending = PendingFrames(pipeline, pose_wait_s)
        self.report_period_s = report_period_s
        self.backstop = backstop
        self.freeze = FrameFreezeDetector()
        self.frame_t_s: float | None = None  # the newest frame's arrival
        self.map_t_s: float | None = None  # the newest report's
        self.reports = 0
        self._next_report_s: float | None = None  # None: the first poll reports
        self._pose: PoseSample | None = None  # the newest
        self.clearance_band_m = clearance_band_m
        self.clearance_m: float | None = None
        self._next_clearance_s = -float("inf")

    @classmethod
    def from_config(cls, config: Config, backstop: bool = True) -> PerceptionCore:
        """As the config says; `backstop=False`: no sectors (nobody to send them)."""
        pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                      mount(config.camera), config.perception.pose_tolerance_s)
        sectors = sector_stream(config, pipeline.mount) if backstop else None
        return cls(pipeline, config.perception.pose_wait_s, 1.0 / map_report_rate_hz(config),
                   sectors, config.backstop.band_half_height_m)

    @property
    def frozen_since_s(self) -> float | None:
        return self.freeze.frozen_since_s

    @property
    def next_report_s(self) -> float | None:
        """When the next report is due (None: at the next poll)."""
        return self._next_report_s

    def add_pose(self, sample: PoseSample) -> None:
        self.pipeline.add_pose(sample)
        if self._pose is None or sample.t_s >= self._pose.t_s:
            self._pose = sample

    def add_frame(self, frame: DepthFrame, now: float) -> FrameNews:
        """A frame that arrived at `now`: its health and sectors now, its mapping at the
        next `poll` (once its pose is in)."""
        self.frame_t_s = now
        self.freeze.update(frame, now)
        sectors = None
        if self.backstop is not None:
            sectors = self.backstop.offer(frame, self.pipeline.poses)
        self.pending.hold(frame)
        return FrameNews(sectors, now, self.freeze.frozen_since_s)

    def poll(self, now: float) -> PerceptionReport | None:
        """Map what is due, then the report if one is due. Reports keep a grid of report
        periods; after a stall (a poll later than a period) the grid restarts at `now`, so
        a late caller gets one report, not a burst of them."""
        self.pending.offer(None, now)
        due = self._next_report_s
        if due is not None and now + SAME_TIME_S < due:
            return None
        on_time = due is not None and now - due < self.report_period_s
        self._next_report_s = (due if on_time else now) + self.report_period_s
        self.map_t_s = now
        self.reports += 1
        stats = {k: v for k, v in asdict(self.pipeline.stats).items() if k != "total_ms"}
        return PerceptionReport(now, stats, {}, self.pipeline.map.export(now),
                                self.backstop.latest if self.backstop is not None else None,
                                self.frame_t_s, self.freeze.frozen_since_s,
                                self._clearance(now))

    def _clearance(self, now: float) -> float | None:
        """From the newest pose to the nearest mapped obstacle, measured every
        CLEARANCE_PERIOD_S at most (inf: none within CLEARANCE_REACH_M)."""
        if self._pose is not None and now + SAME_TIME_S >= self._next_clearance_s:
            self._next_clearance_s = now + CLEARANCE_PERIOD_S
            self.clearance_m = clearance_m(self.pipeline.map.tree, self._pose.position_ned,
                                           CLEARANCE_REACH_M,
                                           self.clearance_band_m or CLEARANCE_REACH_M)
        return self.clearance_m
