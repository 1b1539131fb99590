"""The companion computer's perception, in memory: the simulated D435 renders the world at
the vehicle's true pose, and PerceptionCore, the rules the perception process runs, maps it
with the poses the daemon received over MAVLink, on the simulated clock. Its reports go to
the planning service as the daemon's perception loop hands them on, so in-memory flights
avoid obstacles as the daemon does, only faster than real time.

The camera's and the CPU's faults are this wrapper's, not the core's: a camera that delivers
nothing or the same image again, and a worker starved of time (`starve_every`,
`starve_late_s`), which the fault suite injects (bench/faults.py).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from avoidd.clock import SAME_TIME_S
from avoidd.config import Config
from avoidd.geometry import Pose
from avoidd.perception.backstop import ObstacleSectors
from avoidd.perception.core import IDLE_POLL_S, PerceptionCore, PerceptionReport
from avoidd.perception.pipeline import PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.frame import DepthFrame, Intrinsics
from avoidd.sim.camera_task import true_body_pose
from avoidd.sim.depth_camera import CameraModel, render
from avoidd.sim.planning_pump import SimulatedPlanning
from avoidd.sim.vehicle import SimVehicle
from avoidd.sim.world import World


class PipelinePoses:
    """A PoseSink that hands poses straight to the core (no shared memory needed)."""

    def __init__(self, core: PerceptionCore) -> None:
        self.core = core
        self.autopilot_offset_s: float | None = None

    def write(self, sample: PoseSample) -> None:
        self.core.add_pose(sample)


class OnboardPerception:
    """Call `tick(now)` after every simulator step. It renders a frame when one is due and
    feeds it to the core, and polls the core when the worker's loop would: on each frame,
    and IDLE_POLL_S after the last poll when none came (its read timing out); each
    report's map goes to the planner. The backstop's newest sectors are `sectors`; `poll_sectors`
    hands each out once, as PerceptionProcess.poll_sectors does, for the MAVLink side."""

    def __init__(self, config: Config, world: World, vehicle: SimVehicle,
                 planning: SimulatedPlanning, camera_fps: float = 15.0, seed: int = 0) -> None:
        cam = config.camera
        self.model = CameraModel(width=cam.width, height=cam.height, fx=cam.fx, fy=cam.fy,
                                 cx=cam.cx, cy=cam.cy, depth_scale_m=cam.depth_scale_m,
                                 fps=camera_fps, seed=seed)
        self.intrinsics = Intrinsics(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy,
                                     cam.depth_scale_m)
        self.world = world
        self.vehicle = vehicle
        self.planning = planning
        self.core = PerceptionCore.from_config(config)
        self.mount: Pose = self.core.pipeline.mount  # the camera the core maps frames from
        self.poses = PipelinePoses(self.core)
        self.sectors: ObstacleSectors | None = None
        self._polled: ObstacleSectors | None = None
        self.rng = self.model.rng()
        self.frame_period_s = 1.0 / camera_fps
        self._next_frame_s = 0.0
        self._seq = 0
        self.frames = 0  # rendered and fed to the core
        self.clearance_m: float | None = None  # the newest report's (for the GCS)
        # Camera faults: "drop" delivers no frames, "freeze" delivers the last one again
        # and again, as a hung driver does.
        self.fault: str | None = None
        self._last_depth = None
        # A CPU starved of time: only every `starve_every`-th frame due is read (the worker
        # is busy when the others come), and the worker goes round its loop (maps, reports)
        # only `starve_late_s` after each read, as one whose every loop takes that long.
        self.starve_every = 1
        self.starve_late_s = 0.0
        self._due_frames = 0
        self._busy_until: deque[float] = deque()  # each read frame's loop ends then
        self._next_poll_s = 0.0  # the worker's read times out then, if no frame comes
        self.record: Callable[[DepthFrame], None] | None = None  # each frame read, if set

    @property
    def pipeline(self) -> PerceptionPipeline:
        return self.core.pipeline

    @property
    def frame_t_s(self) -> float | None:
        """The newest frame's arrival."""
        return self.core.frame_t_s

    @property
    def frozen_since_s(self) -> float | None:
        return self.core.frozen_since_s

    @property
    def map_t_s(self) -> float | None:
        """The newest map handed to planning."""
        return self.core.map_t_s

    def tick(self, now: float) -> None:
        read = False
        if now + SAME_TIME_S >= self._next_frame_s:
            self._next_frame_s = now + self.frame_period_s
            self._due_frames += 1
            if self._due_frames % self.starve_every == 0:
                read = self._read(now)
        if not self.starved:
            self._busy_until.clear()
            if read or now + SAME_TIME_S >= self._next_poll_s:
                self._next_poll_s = now + IDLE_POLL_S
                self._hand_on(self.core.poll(now), now)
            return
        if self._busy_until and self._busy_until[0] <= now + SAME_TIME_S:
            while self._busy_until and self._busy_until[0] <= now + SAME_TIME_S:
                self._busy_until.popleft()
            self._hand_on(self.core.poll(now), now)

    @property
    def starved(self) -> bool:
        return self.starve_every > 1 or self.starve_late_s > 0.0

    def poll_sectors(self) -> ObstacleSectors | None:
        """The newest sectors if not handed out yet, else None."""
        if self.sectors is self._polled:
            return None
        self._polled = self.sectors
        return self.sectors

    def _hand_on(self, report: PerceptionReport | None, now: float) -> None:
        """What the daemon's perception loop does with a report: the map to the planner."""
        if report is None:
            return
        self.clearance_m = report.clearance_m
        next_s = self.core.next_report_s
        if next_s is not None:
            self.planning.expect_map(next_s)
        self.planning.submit_map(report.map, now)

    def _read(self, now: float) -> bool:
        """Render and feed a frame; False when the camera delivers none."""
        if self.fault == "drop":
            return False
        if self.fault == "freeze" and self._last_depth is not None:
            depth = self._last_depth
        else:
            _, body = true_body_pose(self.vehicle)
            depth = render(self.model, self.world, self.vehicle.truth.t_s,
                           body.compose(self.mount), self.rng)
        self._last_depth = depth
        self._seq += 1
        frame = DepthFrame.checked(depth, self.intrinsics, now, self._seq)
        if self.record is not None:
            self.record(frame)
        news = self.core.add_frame(frame, now)
        self.sectors = news.sectors or self.sectors
        self.frames += 1
        if self.starved:
            self._busy_until.append(now + self.starve_late_s)
        return True
