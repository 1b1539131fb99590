"""The perception parts of the config, turned into the settings objects the modules take."""

from __future__ import annotations

import dataclasses
import math

from avoidd.config import CameraConfig, Config
from avoidd.geometry import Pose, camera_mount
from avoidd.mapping.settings import MapSettings
from avoidd.sensing.filters import FilterSettings
from avoidd.sensing.frame import Intrinsics


def intrinsics(camera: CameraConfig) -> Intrinsics:
    return Intrinsics(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                      camera.depth_scale_m).validate()


def mount(camera: CameraConfig) -> Pose:
    """Camera -> body from the mount_* keys."""
    return camera_mount((camera.mount_x_m, camera.mount_y_m, camera.mount_z_m),
                        camera.mount_roll_deg, camera.mount_pitch_deg, camera.mount_yaw_deg)


def filter_settings(config: Config) -> FilterSettings:
    p = config.perception
    return FilterSettings(
        min_depth_m=p.min_depth_m, max_depth_m=p.max_depth_m, median_ksize=p.median_ksize,
        flying_pixel_m=p.flying_pixel_m, decimation=p.decimation,
        voxel_m=config.map.resolution_m, min_points_per_voxel=p.min_points_per_voxel,
        airframe_box_m=(p.airframe_half_x_m, p.airframe_half_y_m, p.airframe_half_z_m),
        ground_clearance_m=p.ground_clearance_m,
        no_return_free_m=p.no_return_free_m,
        carve_radius_m=config.map.max_range_m + config.map.resolution_m,
    ).validate()


def map_settings(config: Config) -> MapSettings:
    """The map section, plus the box marked free around the vehicle: the airframe (the
    planning box less its margin) over any yaw, grown by a voxel and a half, which covers
    what the planner checks to be seen free around its start."""
    p, res = config.planning, config.map.resolution_m
    hx, hy, hz = (max(0.0, size / 2 - p.margin_m) for size in (p.box_x_m, p.box_y_m, p.box_z_m))
    r = math.hypot(hx, hy) + 1.5 * res
    return dataclasses.replace(MapSettings.from_config(config.map),
                               vehicle_clear_half_m=(r, r, hz + 1.5 * res))
