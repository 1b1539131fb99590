from __future__ import annotations

import textwrap
from pathlib import Path

from avoidd.config import default_config
from avoidd.geometry import Pose, camera_mount
from avoidd.perception.pipeline import PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.frame import DepthFrame, Intrinsics
from avoidd.settings_from_config import filter_settings, map_settings
from avoidd.sim.depth_camera import CameraModel, render
from avoidd.sim.world import World, load_world
from avoidd.sim.world_file import parse_world_text

FRAME_S = 1 / 30
# A wall whose near face is 3.0 m north of home, standing on the floor.
WALL_3M = """
name: wall
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: true
obstacles:
  - {type: box, center_ned: [3.1, 0.0, -1.5], size_m: [0.2, 8.0, 3.0], yaw_deg: 0}
"""


def world_from_yaml(text: str, tmp_path: Path | None = None) -> World:
    path = (tmp_path or Path(".")) / "test_world.yaml"
    return World(parse_world_text(textwrap.dedent(text), path))


def shipped_world(name: str) -> World:
    return load_world(Path(__file__).resolve().parents[2] / "worlds" / f"{name}.yaml")


class Rig:
    """A hovering or moving vehicle with the simulated D435 and the real pipeline."""

    def __init__(self, world: World, mount: Pose | None = None, noise: bool = True,
                 seed: int = 0, max_depth_m: float = 10.0) -> None:
        self.world = world
        self.model = CameraModel(noise=noise, seed=seed, max_depth_m=max_depth_m) if noise \
            else CameraModel(noise=False, dropout_fraction=0.0, flying_pixel_band_px=0,
                             max_depth_m=max_depth_m)
        self.rng = self.model.rng()
        self.mount = mount or camera_mount((0.10, 0.0, 0.0))
        config = default_config()
        self.pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                           self.mount, config.perception.pose_tolerance_s)
        m = self.model
        self.intrinsics = Intrinsics(m.width, m.height, m.fx, m.fy, m.cx, m.cy,
                                     m.depth_scale_m)
        self.seq = 0

    def frame(self, t_s: float, position_ned, yaw_rad: float = 0.0):
        """Pose stream at 30 Hz around t, one rendered frame at t, through the pipeline."""
        for dt in (-FRAME_S, 0.0, FRAME_S):
            self.pipeline.add_pose(PoseSample(t_s + dt, tuple(position_ned), 0.0, 0.0, yaw_rad))
        body = Pose.from_euler(position_ned, 0.0, 0.0, yaw_rad)
        depth = render(self.model, self.world, t_s, body.compose(self.mount), self.rng)
        self.seq += 1
        return self.pipeline.process(DepthFrame.checked(depth, self.intrinsics, t_s, self.seq))
