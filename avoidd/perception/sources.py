"""The depth source the config asks for."""

from __future__ import annotations

import time
from pathlib import Path

from avoidd.clock import Clock
from avoidd.config import Config
from avoidd.perception.pose_ring import PoseRing
from avoidd.sensing.frame import FrameError
from avoidd.sensing.recording import FRAMES_INDEX
from avoidd.sensing.replay_source import PngFolderSource, ReplaySource
from avoidd.sensing.sim_source import SimDepthSource
from avoidd.sensing.source import DepthSource
from avoidd.sensing.v4l2_source import V4l2DepthSource
from avoidd.settings_from_config import intrinsics


def make_source(config: Config, ring: PoseRing, clock: Clock) -> DepthSource | None:
    """None for `camera.source: none`. The simulator stamps frames with its boot clock, which
    the MAVLink side maps to ours through TIMESYNC and shares in the pose ring."""
    cam = config.camera
    if cam.source == "none":
        return None
    if cam.source == "sim":
        def to_local(t_boot_us: int) -> float | None:
            offset = ring.autopilot_offset_s
            return None if offset is None else t_boot_us / 1e6 + offset

        return SimDepthSource(cam.sim_socket, to_local, clock=clock.now)
    if cam.source == "v4l2":
        return V4l2DepthSource(cam.device, intrinsics(cam), cam.fps, cam.latency_s,
                               clock=clock.now)
    folder = Path(cam.replay_path)
    if not cam.replay_path or not folder.is_dir():
        raise FrameError(f"camera.replay_path: {cam.replay_path!r} is not a folder")
    # Standing in for a camera: paced as recorded and stamped on our clock, or no frame
    # would ever meet a live pose.
    def sleep(seconds: float) -> None:
        time.sleep(seconds / clock.scale)

    if (folder / FRAMES_INDEX).exists():
        return ReplaySource(folder, realtime=True, restamp=True, clock=clock.now, sleep=sleep)
    return PngFolderSource(folder, intrinsics(cam), realtime=True, restamp=True,
                           clock=clock.now, sleep=sleep)
