"""The companion computer's perception, in memory: the simulated D435 renders the world at
the vehicle's true pose, and the real pipeline maps it with the poses the daemon received
over MAVLink, on the simulated clock. Map exports go to the planning service as the
perception process would send them, so in-memory flights avoid obstacles exactly as the
daemon does, only faster than real time.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from avoidd.config import Config
from avoidd.geometry import Pose
from avoidd.perception.backstop import ObstacleSectors, sector_stream
from avoidd.perception.pipeline import PendingFrames, PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.planning.service import InlinePlanning
from avoidd.safety.frame_freeze import FrameFreezeDetector
from avoidd.sensing.frame import DepthFrame, Intrinsics
from avoidd.settings_from_config import (
    filter_settings,
    map_report_rate_hz,
    map_settings,
    mount,
)
from avoidd.sim.camera_task import true_body_pose
from avoidd.sim.depth_camera import CameraModel, render
from avoidd.sim.vehicle import SimVehicle
from avoidd.sim.world import World


class PipelinePoses:
    """A PoseSink that hands poses straight to the pipeline (no shared memory needed)."""

    def __init__(self, pipeline: PerceptionPipeline) -> None:
        self.pipeline = pipeline
        self.autopilot_offset_s: float | None = None

    def write(self, sample: PoseSample) -> None:
        self.pipeline.add_pose(sample)


@dataclass
class OnboardStats:
    frames: int = 0
    reports: int = 0
    render_s: float = 0.0
    perception_s: float = 0.0
    report_s: float = 0.0
    leaves: list[int] = field(default_factory=list)


class OnboardPerception:
    """Call `tick(now)` after every simulator step; it renders and maps when frames are due
    and hands the planner a map export at the configured snapshot rate. The backstop's
    sectors of each frame due (`backstop.rate_hz`) are `sectors`; `poll_sectors` hands each
    out once, as PerceptionProcess.poll_sectors does, for the MAVLink side to send."""

    def __init__(self, config: Config, world: World, vehicle: SimVehicle,
                 planning: InlinePlanning, camera_fps: float = 15.0, seed: int = 0) -> None:
        cam = config.camera
        self.model = CameraModel(width=cam.width, height=cam.height, fx=cam.fx, fy=cam.fy,
                                 cx=cam.cx, cy=cam.cy, depth_scale_m=cam.depth_scale_m,
                                 fps=camera_fps, seed=seed)
        self.intrinsics = Intrinsics(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy,
                                     cam.depth_scale_m)
        self.world = world
        self.vehicle = vehicle
        self.planning = planning
        self.mount: Pose = mount(cam)
        self.pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                           self.mount, config.perception.pose_tolerance_s)
        self.poses = PipelinePoses(self.pipeline)
        self.pending = PendingFrames(self.pipeline, config.perception.pose_wait_s)
        self.backstop = sector_stream(config, self.mount)
        self.sectors: ObstacleSectors | None = None
        self._polled: ObstacleSectors | None = None
        self.rng = self.model.rng()
        self.frame_period_s = 1.0 / camera_fps
        self.report_period_s = 1.0 / map_report_rate_hz(config)
        self._next_frame_s = 0.0
        self._next_report_s = 0.0
        self._seq = 0
        self.stats = OnboardStats()
        # Camera faults, for tests and the fault suite: "drop" delivers no frames, "freeze"
        # delivers the last one again and again, as a hung driver does.
        self.fault: str | None = None
        self.freeze = FrameFreezeDetector()
        self.frame_t_s: float | None = None  # the newest frame's arrival
        self.map_t_s: float | None = None  # the newest map handed to planning
        self._last_depth = None
        # A CPU starved of time, for the fault suite: only every `starve_every`-th frame due
        # is read (the worker is busy when the others come), each is mapped `starve_late_s`
        # after it was read (its processing, stretched), and a map goes out only once a
        # frame read since the last one is mapped, as a worker whose every loop takes that
        # long reports.
        self.starve_every = 1
        self.starve_late_s = 0.0
        self._due_frames = 0
        self._late: deque[tuple[float, DepthFrame]] = deque()
        self._mapped_since_report = False

    def tick(self, now: float) -> None:
        while self._late and self._late[0][0] <= now + 1e-9:
            self.pending.offer(self._late.popleft()[1], now)
            self._mapped_since_report = True
        self.pending.offer(None, now)
        if now + 1e-9 >= self._next_frame_s:
            self._next_frame_s = now + self.frame_period_s
            self._due_frames += 1
            if self._due_frames % self.starve_every == 0:
                self._frame(now)
        starved = self.starve_every > 1 or self.starve_late_s > 0.0
        if now + 1e-9 >= self._next_report_s and self.pipeline.stats.inserted and \
                (self._mapped_since_report or not starved):
            self._mapped_since_report = False
            self._next_report_s = now + self.report_period_s
            started = time.perf_counter()
            export = self.pipeline.map.export(now)
            self.stats.report_s += time.perf_counter() - started
            self.stats.reports += 1
            self.stats.leaves.append(export.num_leaves)
            self.planning.expect_map(self._next_report_s)
            self.planning.submit_map(export, now)
            self.map_t_s = now

    def poll_sectors(self) -> ObstacleSectors | None:
        """The newest sectors if not handed out yet, else None."""
        if self.sectors is self._polled:
            return None
        self._polled = self.sectors
        return self.sectors

    def _frame(self, now: float) -> None:
        if self.fault == "drop":
            return
        started = time.perf_counter()
        if self.fault == "freeze" and self._last_depth is not None:
            depth = self._last_depth
        else:
            _, body = true_body_pose(self.vehicle)
            depth = render(self.model, self.world, self.vehicle.truth.t_s,
                           body.compose(self.mount), self.rng)
        self._last_depth = depth
        rendered = time.perf_counter()
        self._seq += 1
        frame = DepthFrame.checked(depth, self.intrinsics, now, self._seq)
        self.frame_t_s = now
        self.freeze.update(frame, now)
        if self.backstop is not None:
            self.sectors = self.backstop.offer(frame, self.pipeline.poses) or self.sectors
        if self.starve_late_s > 0.0:
            self._late.append((now + self.starve_late_s, frame))
        else:
            self.pending.offer(frame, now)
            self._mapped_since_report = True
        self.stats.frames += 1
        self.stats.render_s += rendered - started
        self.stats.perception_s += time.perf_counter() - rendered
