"""The backstop's sector stream: its rate against the camera's, levelling with the poses,
the config switch, and the message it makes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from synthetic_depth import D435_640, Rect, render_depth

from avoidd.config import default_config
from avoidd.geometry import Pose, camera_mount
from avoidd.perception.backstop import SectorStream, sector_stream
from avoidd.sensing.frame import DepthFrame
from avoidd.sensing.pose_history import PoseHistory
from avoidd.settings_from_config import sector_settings

MOUNT = camera_mount((0.0, 0.0, 0.0))


def floor_frame(t_s: float, pitch_rad: float, down_m: float) -> DepthFrame:
    """The level ground `down_m` below a camera at the body origin, pitched by `pitch_rad`."""
    r = Pose.from_euler((0, 0, 0), 0.0, pitch_rad, 0.0).compose(MOUNT).rotation.T
    floor = Rect(tuple(r @ np.array([0.0, 0.0, down_m])), tuple(r[:, 0]), tuple(r[:, 1]),
                 30.0, 30.0)
    depth = np.round(render_depth([floor], D435_640) / 0.001).astype(np.uint16)
    return DepthFrame.checked(depth, D435_640, t_s, round(t_s * 1000))


def stream(rate_hz: float = 10.0) -> SectorStream:
    return SectorStream(sector_settings(default_config()), MOUNT, rate_hz, 0.05)


@pytest.mark.parametrize(("fps", "least", "most"), [(30, 10, 11), (15, 10, 11), (8, 8, 8)])
def test_rate_follows_the_config_and_never_drops_below_it_for_lack_of_frames(
        fps: int, least: int, most: int) -> None:
    s, poses = stream(), PoseHistory()
    frame = floor_frame(0.0, 0.0, 0.9)
    sent = sum(s.offer(dataclasses.replace(frame, t_s=k / fps), poses) is not None
               for k in range(fps))  # one second of frames
    assert least <= sent <= most


def test_frames_are_levelled_with_the_pose_at_their_time() -> None:
    pitch = math.radians(-20.0)
    poses = PoseHistory()
    for t in (0.9, 1.0, 1.1):
        poses.add(t, Pose.from_euler((0.0, 0.0, -3.0), 0.0, pitch, 0.0))
    s = stream()
    got = s.offer(floor_frame(1.0, pitch, 0.9), poses)
    assert got is not None and got.levelled
    assert got.distances_cm[0] == got.max_cm + 1  # the ground seen nose down: not an obstacle
    later = s.offer(floor_frame(1.15, pitch, 0.9), poses)  # newer than every pose
    assert later is not None and later.levelled
    blind = stream().offer(floor_frame(1.0, pitch, 0.9), PoseHistory())
    assert blind is not None and not blind.levelled
    assert blind.distances_cm[0] < blind.max_cm  # unlevelled, the ground looks like a wall


def test_the_config_can_turn_it_off() -> None:
    config = default_config()
    assert sector_stream(config, MOUNT) is not None
    off = dataclasses.replace(config, backstop=dataclasses.replace(config.backstop,
                                                                   obstacle_distance=False))
    assert sector_stream(off, MOUNT) is None


def test_sectors_make_their_message() -> None:
    got = stream().offer(floor_frame(2.5, 0.0, 0.9), PoseHistory())
    assert got is not None
    msg = got.message()
    assert list(msg.distances) == got.distances_cm.tolist()
    assert (msg.min_distance, msg.max_distance) == (35, 800)
    assert msg.time_usec == 2_500_000
