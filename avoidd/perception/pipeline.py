"""One depth frame to one map update: pose at the frame's time, filters, OctoMap insert.

No threads, sockets or clocks here: the worker process feeds frames and poses in, and the
same code replays a recording to the same map every time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from avoidd.geometry import Pose
from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.settings import MapSettings
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.filters import FilterResult, FilterSettings, process
from avoidd.sensing.frame import DepthFrame
from avoidd.sensing.pose_history import PoseHistory


@dataclass
class PerceptionStats:
    frames: int = 0
    inserted: int = 0
    dropped_no_pose: int = 0
    dropped_invalid: int = 0  # frames `DepthFrame.checked` would have refused
    last_invalid: str = ""  # what was wrong with the last of them
    empty: int = 0
    last_filter_ms: float = 0.0
    last_insert_ms: float = 0.0
    last_total_ms: float = 0.0
    total_ms: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class FrameOutcome:
    status: str  # inserted | no_pose | empty | invalid
    points: int = 0
    filter_ms: float = 0.0
    insert_ms: float = 0.0

    @property
    def total_ms(self) -> float:
        return self.filter_ms + self.insert_ms


class PerceptionPipeline:
    def __init__(self, filters: FilterSettings, map_settings: MapSettings, mount: Pose,
                 pose_tolerance_s: float = 0.05, keep_timings: bool = False) -> None:
        self.filters = filters.validate()
        self.mount = mount  # camera -> body
        self.pose_tolerance_s = pose_tolerance_s
        self.poses = PoseHistory()
        self.map = LocalMap(map_settings)
        self.stats = PerceptionStats()
        self.last_result: FilterResult | None = None  # the last placed frame's filter output
        self._keep_timings = keep_timings

    def add_pose(self, sample: PoseSample) -> None:
        self.poses.add(sample.t_s, Pose.from_euler(sample.position_ned, sample.roll_rad,
                                                   sample.pitch_rad, sample.yaw_rad))

    def process(self, frame: DepthFrame) -> FrameOutcome:
        """Place `frame` with the pose interpolated at its timestamp and insert it. A frame
        the filters cannot take (one built without `DepthFrame.checked`) is counted and
        dropped: raising here would end the perception process."""
        self.stats.frames += 1
        problem = frame.problem()
        if problem is not None:
            self.stats.dropped_invalid += 1
            self.stats.last_invalid = problem
            return FrameOutcome("invalid")
        body_to_world = self.poses.at(frame.t_s, self.pose_tolerance_s)
        if body_to_world is None:
            self.stats.dropped_no_pose += 1
            return FrameOutcome("no_pose")
        camera_to_world = body_to_world.compose(self.mount)
        result = self.last_result = process(frame, camera_to_world, body_to_world, self.filters)
        started = time.perf_counter()
        self.map.recenter(np.asarray(body_to_world.translation))
        self.map.clear_vehicle_box(np.asarray(body_to_world.translation))
        rays = result.rays_world
        if len(rays) == 0:
            self.stats.empty += 1
            outcome = FrameOutcome("empty", 0, result.ms, 0.0)
        else:
            self.map.insert(rays, result.origin_world, frame.t_s)
            if len(result.no_return_world):
                self.map.insert_free(result.no_return_world, result.origin_world,
                                     self.filters.no_return_free_m)
            self.stats.inserted += 1
            outcome = FrameOutcome("inserted", len(result.points_world), result.ms,
                                   (time.perf_counter() - started) * 1000.0)
        self.stats.last_filter_ms = outcome.filter_ms
        self.stats.last_insert_ms = outcome.insert_ms
        self.stats.last_total_ms = outcome.total_ms
        if self._keep_timings:
            self.stats.total_ms.append(outcome.total_ms)
        return outcome


class PendingFrame:
    """The newest frame, held until the pose stream has caught up with its timestamp: the
    rule the live worker and the replay share, so both place frames alike."""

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
