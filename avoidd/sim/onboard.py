"""The companion computer's perception, in memory: the simulated D435 renders the world at
the vehicle's true pose, and the real pipeline maps it with the poses the daemon received
over MAVLink, on the simulated clock. Map exports go to the planning service as the
perception process would send them, so in-memory flights avoid obstacles exactly as the
daemon does, only faster than real time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from avoidd.config import Config
from avoidd.geometry import Pose
from avoidd.perception.pipeline import PendingFrame, PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.perception.settings import filter_settings, map_settings, mount
from avoidd.planning.from_config import map_report_rate_hz
from avoidd.planning.service import InlinePlanning
from avoidd.sensing.frame import DepthFrame, Intrinsics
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
    and hands the planner a map export at the configured snapshot rate."""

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
        self.pending = PendingFrame(self.pipeline, config.perception.pose_tolerance_s)
        self.rng = self.model.rng()
        self.frame_period_s = 1.0 / camera_fps
        self.report_period_s = 1.0 / map_report_rate_hz(config)
        self._next_frame_s = 0.0
        self._next_report_s = 0.0
        self._seq = 0
        self.stats = OnboardStats()

    def tick(self, now: float) -> None:
        self.pending.offer(None, now)
        if now + 1e-9 >= self._next_frame_s:
            self._next_frame_s = now + self.frame_period_s
            self._frame(now)
        if now + 1e-9 >= self._next_report_s and self.pipeline.stats.inserted:
            self._next_report_s = now + self.report_period_s
            started = time.perf_counter()
            export = self.pipeline.map.export(now)
            self.stats.report_s += time.perf_counter() - started
            self.stats.reports += 1
            self.stats.leaves.append(export.num_leaves)
            self.planning.expect_map(self._next_report_s)
            self.planning.submit_map(export, now)

    def _frame(self, now: float) -> None:
        started = time.perf_counter()
        _, body = true_body_pose(self.vehicle)
        depth = render(self.model, self.world, self.vehicle.truth.t_s,
                       body.compose(self.mount), self.rng)
        rendered = time.perf_counter()
        self._seq += 1
        self.pending.offer(DepthFrame.checked(depth, self.intrinsics, now, self._seq), now)
        self.stats.frames += 1
        self.stats.render_s += rendered - started
        self.stats.perception_s += time.perf_counter() - rendered
