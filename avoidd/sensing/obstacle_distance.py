"""From a depth frame to the 72 horizontal sectors of MAVLink OBSTACLE_DISTANCE, for the
autopilot's own proximity avoidance: the backstop if our planner fails.

The frame is decimated to the nearest depth per block (so a thin pole seen by any pixel
survives), back-projected through the same cached ray table as the map's filters, and moved
into the body frame with the camera mount; with the vehicle's roll and pitch it is levelled,
so the band is true height and the range true horizontal distance. Points within
`band_half_height_m` above or below the body origin count (ground and ceiling do not), as do
points outside the airframe box. Sector j spans bearings [5j - 2.5, 5j + 2.5) degrees
clockwise from the nose (angle_offset 0: ArduPilot reads sector j as centred on j * increment
+ angle_offset), and holds the `min_points`-th nearest horizontal range in cm, so one speckle
of noise cannot brake the vehicle. Sectors outside the camera's view are UINT16_MAX
(unknown); sectors in view with nothing in range are max_distance + 1, MAVLink's "no
obstacle". ArduPilot ignores both, and 0, and anything outside [min_distance, max_distance].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from avoidd.geometry import Pose, rotation_from_euler
from avoidd.sensing.filters import _decimate_nearest, _ray_table, back_project, to_world
from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics

__all__ = ["SECTORS", "SECTOR_DEG", "UNKNOWN_CM", "SectorSettings", "obstacle_sectors"]

SECTORS = 72
SECTOR_DEG = 360.0 / SECTORS
UNKNOWN_CM = 65535  # MAVLink OBSTACLE_DISTANCE: UINT16_MAX = unknown / not used
_KEY_SHIFT = 16  # sort keys: sector << 16 | range_cm; ranges are capped below 2^16 cm


@dataclass(frozen=True)
class SectorSettings:
    """From the `backstop` and `perception` sections (built by avoidd.settings_from_config),
    and two constants of the method."""

    band_half_height_m: float  # level-frame height band around the body origin
    min_depth_m: float  # the sensor's nearest trustworthy depth (optical axis)
    max_range_m: float  # horizontal; further points are no obstacle
    airframe_box_m: tuple[float, float, float]  # half extents, body
    ground_clearance_m: float  # with the height known, points this near the ground drop
    decimation: int = 4  # nearest depth per n x n block
    min_points: int = 3  # a sector's range is its min_points-th nearest point

    def validate(self) -> SectorSettings:
        """Raise FrameError naming the first unusable field; returns self for chaining."""
        for name in ("band_half_height_m", "min_depth_m", "max_range_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise FrameError(f"sectors.{name} must be finite and > 0, got {value!r}")
        if self.max_range_m * 100 >= UNKNOWN_CM - 1:
            raise FrameError(f"sectors.max_range_m must be below {(UNKNOWN_CM - 1) / 100} m")
        if self.decimation not in (1, 2, 4):
            raise FrameError(f"sectors.decimation must be 1, 2 or 4, got {self.decimation!r}")
        if not (isinstance(self.min_points, int) and self.min_points >= 1):
            raise FrameError(f"sectors.min_points must be an integer >= 1, "
                             f"got {self.min_points!r}")
        box = self.airframe_box_m
        if len(box) != 3 or not all(math.isfinite(h) and h >= 0 for h in box):
            raise FrameError(f"sectors.airframe_box_m must be three half extents >= 0, "
                             f"got {box!r}")
        if not (math.isfinite(self.ground_clearance_m) and self.ground_clearance_m >= 0):
            raise FrameError(f"sectors.ground_clearance_m must be >= 0, "
                             f"got {self.ground_clearance_m!r}")
        return self

    @property
    def min_distance_cm(self) -> int:
        """Nothing nearer can be reported: it would be inside the airframe box."""
        return max(1, math.floor(100 * min(self.airframe_box_m[:2])))

    @property
    def max_distance_cm(self) -> int:
        return math.floor(100 * self.max_range_m)


def obstacle_sectors(frame: DepthFrame, mount: Pose, settings: SectorSettings,
                     roll_pitch_rad: tuple[float, float] | None = None,
                     height_m: float | None = None) -> np.ndarray:
    """72 horizontal distances (uint16 cm) around the body, sector 0 straight ahead.

    `mount` is camera -> body. `roll_pitch_rad`: the vehicle's attitude at the frame's time,
    to level the points (None: the body frame as it is). `height_m`: of the body origin above
    the ground, to drop the ground while near it (None: unknown, keep the band).
    """
    depth = frame.depth
    expected = (frame.intrinsics.height, frame.intrinsics.width)
    if not isinstance(depth, np.ndarray) or depth.dtype != np.uint16 or depth.shape != expected:
        shape = getattr(depth, "shape", None)
        dtype = getattr(depth, "dtype", type(depth).__name__)
        raise FrameError(f"obstacle sectors need a uint16 depth image of {expected[0]}x"
                         f"{expected[1]} (HxW) as the intrinsics say, got {dtype} {shape}")
    k = settings.decimation
    intrinsics = frame.intrinsics.decimated(k)
    d = _decimate_nearest(depth, k) if k > 1 else depth
    lo = max(1, math.ceil(settings.min_depth_m / intrinsics.depth_scale_m))
    d = np.where(d >= lo, d, np.uint16(0))
    to_level = _leveller(mount, roll_pitch_rad)
    points = to_world(back_project(d, intrinsics), to_level)
    out = np.full(SECTORS, UNKNOWN_CM, dtype=np.uint16)
    out[_in_view(intrinsics, to_level.rotation)] = settings.max_distance_cm + 1
    if len(points) == 0:
        return out
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    ceiling = settings.band_half_height_m
    if height_m is not None:
        ceiling = min(ceiling, height_m - settings.ground_clearance_m)
    keep = (z >= -settings.band_half_height_m) & (z <= ceiling)
    hx, hy, hz = settings.airframe_box_m
    keep &= (np.abs(x) > hx) | (np.abs(y) > hy) | (np.abs(z) > hz)
    x, y = x[keep], y[keep]
    rng = np.hypot(x, y)
    near = rng <= settings.max_range_m
    if not near.any():
        return out
    x, y, rng = x[near], y[near], rng[near]
    sector = np.rint(np.degrees(np.arctan2(y, x)) / SECTOR_DEG).astype(np.int64) % SECTORS
    cm = np.maximum(np.floor(rng * 100.0).astype(np.int64), settings.min_distance_cm)
    keys = np.sort((sector << _KEY_SHIFT) | cm)
    starts = np.searchsorted(keys, np.arange(SECTORS + 1, dtype=np.int64) << _KEY_SHIFT)
    counts = np.diff(starts)
    full = np.flatnonzero(counts >= settings.min_points)
    picked = keys[starts[full] + settings.min_points - 1] & ((1 << _KEY_SHIFT) - 1)
    out[full] = picked.astype(np.uint16)
    return out


def _leveller(mount: Pose, roll_pitch_rad: tuple[float, float] | None) -> Pose:
    """Camera -> levelled body (yaw-only frame): the mount, then the vehicle's roll and pitch."""
    if roll_pitch_rad is None:
        return mount
    level = Pose(rotation_from_euler(roll_pitch_rad[0], roll_pitch_rad[1], 0.0), np.zeros(3))
    return level.compose(mount)


def _in_view(intrinsics: Intrinsics, rotation: np.ndarray) -> np.ndarray:
    """Sectors whose centre bearing lies within the horizontal span of the image's border rays.

    The span is measured from the optical axis's bearing, so it may straddle the tail.
    """
    x_over_z, y_over_z = _ray_table(intrinsics)
    w, h = intrinsics.width, intrinsics.height
    rows = np.arange(h) * w
    border = np.concatenate([np.arange(w), rows[-1] + np.arange(w), rows, rows + w - 1])
    rays = np.stack([x_over_z[border], y_over_z[border], np.ones(border.size, np.float32)])
    rays = rotation @ rays
    axis = rotation[:, 2]
    if math.hypot(axis[0], axis[1]) < 1e-6:  # looking straight up or down: no bearing
        return np.zeros(SECTORS, dtype=bool)
    centre = math.degrees(math.atan2(axis[1], axis[0]))
    rel = (np.degrees(np.arctan2(rays[1], rays[0])) - centre + 180.0) % 360.0 - 180.0
    lo, hi = float(rel.min()), float(rel.max())
    sector_rel = (np.arange(SECTORS) * SECTOR_DEG - centre + 180.0) % 360.0 - 180.0
    return (sector_rel >= lo) & (sector_rel <= hi)
