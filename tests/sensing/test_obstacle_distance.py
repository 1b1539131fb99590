"""Depth frame -> the 72 OBSTACLE_DISTANCE sectors: bearings, the height band, the ground,
missing depth, noise, and bad frames."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import shipped_settings
from synthetic_depth import D435_640, Rect, noisy_depth, render_depth

from avoidd.geometry import Pose, camera_mount, rotation_from_euler
from avoidd.sensing.frame import DepthFrame, FrameError
from avoidd.sensing.obstacle_distance import UNKNOWN_CM, obstacle_sectors

SETTINGS = shipped_settings.sectors(max_range_m=5.0, airframe_box_m=(0.0, 0.0, 0.0)).validate()
CLEAR = SETTINGS.max_distance_cm + 1  # MAVLink: max_distance + 1 = no obstacle
LEVEL = camera_mount((0.0, 0.0, 0.0))
HALF_FOV_DEG = math.degrees(math.atan(D435_640.cx / D435_640.fx))  # 39.7


def frame_of(scene: list[Rect]) -> DepthFrame:
    z = render_depth(scene, D435_640)
    depth = np.round(z / D435_640.depth_scale_m).astype(np.uint16)
    return DepthFrame.checked(depth, D435_640, 0.0, 1)


def facing_wall(distance_m: float, centre_down_m: float = 0.0, half_height_m: float = 5.0,
                half_width_m: float = 20.0) -> Rect:
    """A wall square to the optical axis (camera frame: x right, y down, z ahead)."""
    return Rect((0.0, centre_down_m, distance_m), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                half_width_m, half_height_m)


def floor_seen_from(to_level: Pose, down_m: float) -> Rect:
    """The level plane `down_m` below the body origin, in the camera frame of `to_level`."""
    r = to_level.rotation.T
    centre = r @ (np.array([0.0, 0.0, down_m]) - to_level.translation)
    return Rect(tuple(centre), tuple(r[:, 0]), tuple(r[:, 1]), 30.0, 30.0)


def sector(bearing_deg: float) -> int:
    return round(bearing_deg / 5.0) % 72


def test_a_wall_ahead_fills_the_front_sectors_and_leaves_the_sides_unknown() -> None:
    out = obstacle_sectors(frame_of([facing_wall(2.0)]), LEVEL, SETTINGS)
    assert out.dtype == np.uint16 and out.shape == (72,)
    assert out[0] == 200
    for bearing in range(-35, 36, 5):  # each sector's nearest bearing is its inner edge
        expected = 200 / math.cos(math.radians(max(abs(bearing) - 2.5, 0.0)))
        assert expected - 1 <= out[sector(bearing)] <= expected + 2, bearing
    sides = [j for j in range(72) if abs((j * 5 + 180) % 360 - 180) > HALF_FOV_DEG + 2.5]
    assert sides and all(out[j] == UNKNOWN_CM for j in sides)


def test_a_wall_to_the_right_with_the_camera_turned_right() -> None:
    right = camera_mount((0.0, 0.0, 0.0), yaw_deg=90.0)
    out = obstacle_sectors(frame_of([facing_wall(2.0)]), right, SETTINGS)
    assert out[sector(90)] == 200
    assert out[sector(0)] == UNKNOWN_CM and out[sector(-90)] == UNKNOWN_CM


def test_the_mount_offset_is_part_of_the_range() -> None:
    ahead = camera_mount((0.3, 0.0, 0.0))  # the camera 30 cm ahead of the body origin
    assert obstacle_sectors(frame_of([facing_wall(2.0)]), ahead, SETTINGS)[0] == 230


def test_what_is_above_the_band_is_no_obstacle() -> None:
    high = facing_wall(2.0, centre_down_m=-1.5, half_height_m=0.5)  # 1 to 2 m up
    low = Rect((0.0, 0.0, 3.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.3, 0.3)  # in the band
    out = obstacle_sectors(frame_of([high]), LEVEL, SETTINGS)
    assert set(out.tolist()) == {CLEAR, UNKNOWN_CM}  # in view and clear, or out of view
    both = obstacle_sectors(frame_of([high, low]), LEVEL, SETTINGS)
    assert both[0] == 300


def test_missing_depth_is_no_obstacle() -> None:
    empty = DepthFrame.checked(np.zeros((480, 640), np.uint16), D435_640, 0.0, 1)
    out = obstacle_sectors(empty, LEVEL, SETTINGS)
    assert out[0] == CLEAR and out[sector(90)] == UNKNOWN_CM
    holes = frame_of([facing_wall(2.0)])
    holes.depth[:, ::2] = 0  # every other column lost
    assert obstacle_sectors(holes, LEVEL, SETTINGS)[0] == 200


def test_a_lone_speckle_is_not_an_obstacle() -> None:
    frame = DepthFrame.checked(np.zeros((480, 640), np.uint16), D435_640, 0.0, 1)
    frame.depth[240, 320] = 1000  # one pixel at 1 m
    assert obstacle_sectors(frame, LEVEL, SETTINGS)[0] == CLEAR
    assert obstacle_sectors(frame, LEVEL, shipped_settings.sectors(min_points=1))[0] == 100


def test_the_floor_of_a_nose_down_vehicle_is_levelled_out_of_the_band() -> None:
    roll_pitch = (0.0, math.radians(-20.0))  # accelerating: nose down
    to_level = Pose(rotation_from_euler(*roll_pitch, 0.0), np.zeros(3)).compose(LEVEL)
    frame = frame_of([floor_seen_from(to_level, 0.9)])
    tilted = obstacle_sectors(frame, LEVEL, SETTINGS)  # the body frame: the floor "ahead"
    assert tilted[0] < SETTINGS.max_distance_cm
    levelled = obstacle_sectors(frame, LEVEL, SETTINGS, roll_pitch_rad=roll_pitch)
    assert levelled[0] == CLEAR


def test_the_ground_under_a_landed_vehicle_is_no_obstacle() -> None:
    mount = camera_mount((0.1, 0.0, -0.1))
    frame = frame_of([floor_seen_from(mount, 0.05)])  # the pad 5 cm below the body origin
    assert obstacle_sectors(frame, mount, SETTINGS)[0] < SETTINGS.max_distance_cm
    assert obstacle_sectors(frame, mount, SETTINGS, height_m=0.05)[0] == CLEAR


def test_the_airframe_box_is_not_an_obstacle() -> None:
    box = shipped_settings.sectors(max_range_m=5.0, airframe_box_m=(0.35, 0.35, 0.2))
    out = obstacle_sectors(frame_of([facing_wall(0.32)]), LEVEL, box)  # inside the box
    assert out[0] == CLEAR
    assert box.min_distance_cm == 35


@pytest.mark.parametrize("depth", [np.zeros((480, 639), np.uint16),
                                   np.zeros((480, 640), np.float32)])
def test_a_frame_unlike_its_intrinsics_is_refused(depth: np.ndarray) -> None:
    frame = DepthFrame(depth, D435_640, 0.0, 1)  # built without DepthFrame.checked
    with pytest.raises(FrameError, match="480x640"):
        obstacle_sectors(frame, LEVEL, SETTINGS)


def test_bad_settings_are_refused() -> None:
    with pytest.raises(FrameError, match="decimation"):
        shipped_settings.sectors(decimation=3).validate()
    with pytest.raises(FrameError, match="max_range_m"):
        shipped_settings.sectors(max_range_m=700.0).validate()


def test_a_vga_frame_takes_a_few_milliseconds() -> None:
    frame = DepthFrame.checked(noisy_depth(D435_640), D435_640, 0.0, 1)
    mount = camera_mount((0.1, 0.0, -0.1))
    obstacle_sectors(frame, mount, SETTINGS, (0.05, -0.1), 2.0)
    times = []
    for _ in range(20):
        started = time.perf_counter()
        obstacle_sectors(frame, mount, SETTINGS, (0.05, -0.1), 2.0)
        times.append(time.perf_counter() - started)
    assert np.median(times) < 0.010  # about 1.2 ms on a desktop core; generous for CI
