"""The backstop's sectors, frame by frame: what the perception worker and the in-memory
simulator hand the MAVLink side to send as OBSTACLE_DISTANCE.

Each frame is levelled with the vehicle's roll and pitch at its time (the newest pose if the
frame is newer than every pose: the stream must not wait for the map's pose matching), and
at most `rate_hz` frames a second are turned into sectors. The sectors come from the raw
frame: the map's filters run later and may drop or hold a frame, a backstop must not.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from avoidd.config import Config
from avoidd.geometry import Pose, euler_from_rotation
from avoidd.sensing.frame import DepthFrame
from avoidd.sensing.obstacle_distance import SectorSettings, obstacle_sectors
from avoidd.sensing.pose_history import PoseHistory
from avoidd.settings_from_config import sector_settings

if TYPE_CHECKING:
    from avoidd.mavlink.codec import MAVLinkMessage

_NEWEST_POSE_S = 0.2  # a pose this much older than the frame still levels it


@dataclass(frozen=True, eq=False)
class ObstacleSectors:
    """One frame's 72 sectors (uint16 cm, sector 0 ahead, clockwise) and their frame."""

    t_s: float  # the frame's stamp, our clock
    seq: int
    distances_cm: np.ndarray
    min_cm: int
    max_cm: int
    levelled: bool  # a pose was found to level the frame
    ms: float  # time to compute them

    def message(self) -> MAVLinkMessage:
        """The OBSTACLE_DISTANCE to send (pymavlink is imported here, on the sending side:
        the perception process starts faster without it)."""
        from avoidd.mavlink.obstacle_distance import obstacle_distance_message

        return obstacle_distance_message(self.distances_cm, self.min_cm, self.max_cm,
                                         round(self.t_s * 1e6))


class SectorStream:
    """Frames in, sectors out at no more than `rate_hz` (on average no less either)."""

    def __init__(self, settings: SectorSettings, mount: Pose, rate_hz: float,
                 pose_tolerance_s: float) -> None:
        self.settings = settings.validate()
        self.mount = mount
        self.period_s = 1.0 / rate_hz
        self.pose_tolerance_s = pose_tolerance_s
        self.latest: ObstacleSectors | None = None
        self.count = 0
        self._last_frame_s: float | None = None
        self._due_s: float | None = None

    def offer(self, frame: DepthFrame, poses: PoseHistory) -> ObstacleSectors | None:
        """Sectors of `frame` when one is due, else None; also kept as `latest`."""
        t = frame.t_s
        gap = 0.0 if self._last_frame_s is None else max(t - self._last_frame_s, 0.0)
        self._last_frame_s = t
        # On a grid of due times, the frame nearest each: at 15 fps, 10 Hz is every frame and
        # a half, on average exactly. After a gap in the frames the grid restarts.
        if self._due_s is not None and t + 0.5 * gap < self._due_s:
            return None
        lag = math.inf if self._due_s is None else t - self._due_s
        self._due_s = (self._due_s + self.period_s if lag < self.period_s
                       else t + self.period_s)
        started = time.perf_counter()
        body = self._pose(frame.t_s, poses)
        roll_pitch = height = None
        if body is not None:
            roll, pitch, _ = euler_from_rotation(body.rotation)
            roll_pitch, height = (roll, pitch), -float(body.translation[2])
        distances = obstacle_sectors(frame, self.mount, self.settings, roll_pitch, height)
        self.count += 1
        self.latest = ObstacleSectors(frame.t_s, frame.seq, distances,
                                      self.settings.min_distance_cm,
                                      self.settings.max_distance_cm, body is not None,
                                      (time.perf_counter() - started) * 1000.0)
        return self.latest

    def _pose(self, t_s: float, poses: PoseHistory) -> Pose | None:
        pose = poses.at(t_s, self.pose_tolerance_s)
        newest = poses.newest_s
        if pose is None and newest is not None and 0.0 <= t_s - newest <= _NEWEST_POSE_S:
            pose = poses.at(newest, self.pose_tolerance_s)
        return pose


def sector_stream(config: Config, camera_mount: Pose) -> SectorStream | None:
    """The backstop's sectors from the frames; None when the config turns it off."""
    if not config.backstop.obstacle_distance:
        return None
    return SectorStream(sector_settings(config), camera_mount, config.backstop.rate_hz,
                        config.perception.pose_tolerance_s)
