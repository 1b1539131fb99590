"""One depth frame to one map update: pose at the frame's time, filters, OctoMap insert.

No threads, sockets or clocks here: the worker process feeds frames and poses in, and the
same code replays a recording to the same map every time.
"""

from __future__ import annotations

import time
from collections import deque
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
    superseded: int = 0  # caught up together with a newer frame, which was mapped instead
    map_resets: int = 0  # the position estimate jumped: the map was in the old frame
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
                 pose_tolerance_s: float, keep_timings: bool = False) -> None:
        self.filters = filters.validate()
        self.mount = mount  # camera -> body
        self.pose_tolerance_s = pose_tolerance_s
        self.poses = PoseHistory()
        self.map = LocalMap(map_settings)
        self.epoch = 0
        self.stats = PerceptionStats()
        self.last_result: FilterResult | None = None  # the last placed frame's filter output
        self._keep_timings = keep_timings

    def add_pose(self, sample: PoseSample) -> None:
        """A pose of a new epoch (the estimate jumped) starts a new map and pose history:
        what was mapped, and frames still waiting for an older pose, are in the old frame."""
        if sample.epoch != self.epoch:
            self.epoch = sample.epoch
            self.poses = PoseHistory()
            self.map = LocalMap(self.map.settings)
            self.stats.map_resets += 1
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


class PendingFrames:
    """Frames held until the pose stream has caught up with their timestamps: the rule the
    live worker and the replay share, so both place frames alike.

    Poses come over the MAVLink link and frames do not, so on a slow link (a telemetry radio,
    a loaded serial port) every frame is older than the newest pose when it is read. Frames
    wait up to `max_wait_s` for theirs, in order; when the poses catch up with several at
    once, only the newest of those is mapped (the older ones show nothing it does not, and
    mapping them all would put the map further behind). A frame that waited too long is
    placed with what there is, which is usually no pose: counted, not guessed.
    """

    def __init__(self, pipeline: PerceptionPipeline, max_wait_s: float) -> None:
        self.pipeline = pipeline
        self.max_wait_s = max_wait_s
        self.frames: deque[DepthFrame] = deque()

    def hold(self, frame: DepthFrame) -> None:
        """Queue `frame` without mapping anything yet; the next `offer` places it."""
        self.frames.append(frame)

    def offer(self, frame: DepthFrame | None, now: float) -> None:
        if frame is not None:
            self.hold(frame)
        newest = self.pipeline.poses.newest_s
        caught_up: DepthFrame | None = None
        while self.frames:
            first = self.frames[0]
            if newest is not None and newest >= first.t_s:
                if caught_up is not None:
                    self.pipeline.stats.superseded += 1
                caught_up = self.frames.popleft()
            elif now - first.t_s > self.max_wait_s:
                self.pipeline.process(self.frames.popleft())
            else:
                break
        if caught_up is not None:
            self.pipeline.process(caught_up)
