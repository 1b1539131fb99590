"""From a depth frame to the occupied voxel centres the map inserts, in a few milliseconds.

The thesis's chain was pass-through box, voxel grid and statistical outlier removal in a point
cloud library. On full noisy frames that costs tens of milliseconds (35 ms measured on the
simulated camera, ~120 ms on the synthetic frame here) and leaves 2-3 % spurious points: the
voxel grid thins the dense surfaces but keeps every sparse flying pixel, and the outlier test
misses those that come in lines along an edge. Here the same jobs are done where they are
cheap:
- range limits, a median and a flying-pixel mask on the depth image itself (OpenCV, uint16),
  which removes edge artefacts before they become points;
- decimation (nearest valid depth per block, so a thin obstacle seen by any pixel survives);
- back-projection through a cached per-pixel ray table;
- the airframe box and the take-off ground on the world points;
- a voxel hash (np.unique over packed int64 keys) that keeps voxels with at least
  `min_points_per_voxel` points and returns their centres on OctoMap's grid, so the map
  inserts a few thousand centres instead of tens of thousands of points.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from avoidd.geometry import Pose
from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics

__all__ = [
    "FilterResult",
    "FilterSettings",
    "back_project",
    "drop_airframe",
    "filter_depth",
    "process",
    "to_world",
    "voxel_centres",
]

_U16_MAX = int(np.iinfo(np.uint16).max)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
_KEY_BITS = 21  # per axis: +-2^20 voxels, +-105 km at 0.1 m
_KEY_OFFSET = 1 << (_KEY_BITS - 1)
_KEY_MASK = (1 << _KEY_BITS) - 1


@dataclass(frozen=True)
class FilterSettings:
    """The `perception` section's filters (config.yaml declares their defaults; built by
    avoidd.settings_from_config), and the few constants of the method below them."""

    min_depth_m: float
    max_depth_m: float
    median_ksize: int  # 0 (off), 3 or 5: OpenCV's uint16 median supports only 3 and 5
    flying_pixel_m: float  # per metre of depth; 0 turns the mask off
    decimation: int  # 1, 2 or 4
    voxel_m: float  # the map's resolution, so the centres land on its voxels
    min_points_per_voxel: int
    airframe_box_m: tuple[float, float, float]  # half extents, body FRD
    ground_clearance_m: float  # drop points with down >= -this, near the ground
    # Those free-space rays (see free_space_depth_m) are cut to this length and then kept
    # one per voxel of their end: rays through the same end voxel carve the same line, so
    # this thins them evenly by angle, and every voxel nearer than this is still crossed. It
    # must exceed the map's max_range_m, so the cut ends carve space and mark nothing
    # occupied.
    carve_radius_m: float
    # Pixels with no depth at all, in patches of at least `no_return_patch_px` square (after
    # decimation): open space beyond the camera's reach, mostly sky. They prove the first
    # `no_return_free_m` along them empty; without this, the space at the vehicle's own
    # altitude ahead is never seen in open country (rays that hit the floor pass below it).
    # A black or textureless surface can give no depth too: 0 turns this off.
    no_return_free_m: float
    ground_near_m: float = 1.0  # near the ground: the vehicle within this height of it
    # Readings beyond max_depth_m (range from the camera) and up to this depth are no
    # obstacles, but they prove the space in front of them empty: they only carve free space.
    # Without them, open space beyond the obstacle range would stay unknown forever.
    free_space_depth_m: float = 10.0
    no_return_patch_px: int = 7

    def validate(self) -> FilterSettings:
        """Raise FrameError naming the first unusable field; returns self for chaining."""
        positive = ("min_depth_m", "max_depth_m", "voxel_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise FrameError(f"filter.{name} must be finite and > 0, got {value!r}")
        if self.min_depth_m >= self.max_depth_m:
            raise FrameError(f"filter.min_depth_m ({self.min_depth_m}) must be below "
                             f"max_depth_m ({self.max_depth_m})")
        choices = {"median_ksize": (0, 3, 5), "decimation": (1, 2, 4)}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise FrameError(f"filter.{name} must be one of {allowed}, "
                                 f"got {getattr(self, name)!r}")
        non_negative = ("flying_pixel_m", "ground_clearance_m", "ground_near_m",
                        "free_space_depth_m", "carve_radius_m", "no_return_free_m")
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise FrameError(f"filter.{name} must be finite and >= 0, got {value!r}")
        if not (isinstance(self.min_points_per_voxel, int) and self.min_points_per_voxel >= 1):
            raise FrameError(f"filter.min_points_per_voxel must be an integer >= 1, "
                             f"got {self.min_points_per_voxel!r}")
        box = self.airframe_box_m
        if len(box) != 3 or not all(math.isfinite(h) and h >= 0 for h in box):
            raise FrameError(f"filter.airframe_box_m must be three half extents >= 0, got {box!r}")
        return self


@dataclass(frozen=True, eq=False)
class FilterResult:
    points_world: np.ndarray  # (M, 3) float64 occupied voxel centres, world NED
    origin_world: np.ndarray  # (3,) the camera's position, world NED: the rays' origin
    raw_points: int  # pixels with a depth in the frame as it came
    kept_points: int  # points that survived every filter and went into a kept voxel
    ms: float  # wall time of `process`
    free_world: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))  # carve only
    # Ends of no-return rays, one per voxel, at `no_return_free_m` from the origin: carved
    # free up to there by a second insert with that range (see LocalMap.insert_free).
    no_return_world: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))

    @property
    def rays_world(self) -> np.ndarray:
        """Every ray end for the map: obstacle voxels, then free-space-only ends."""
        if len(self.free_world) == 0:
            return self.points_world
        return np.vstack([self.points_world, self.free_world])

    @property
    def empty(self) -> bool:
        return len(self.points_world) == 0


def filter_depth(depth: np.ndarray, settings: FilterSettings,
                 intrinsics: Intrinsics) -> tuple[np.ndarray, Intrinsics]:
    """Range limits -> median -> flying-pixel mask -> decimation, on the uint16 image.

    Returns a new image (0 = dropped) and the intrinsics that describe it.
    """
    scale = intrinsics.depth_scale_m
    lo = max(1, math.ceil(settings.min_depth_m / scale))
    far = max(settings.max_depth_m, settings.free_space_depth_m)
    hi = min(_U16_MAX, math.floor(far / scale))
    d = cv2.bitwise_and(depth, depth, mask=cv2.inRange(depth, lo, hi))
    if settings.median_ksize:
        d = cv2.medianBlur(d, settings.median_ksize)
    if settings.flying_pixel_m > 0:
        d = _drop_flying_pixels(d, settings.flying_pixel_m)
    if settings.decimation > 1:
        d = _decimate_nearest(d, settings.decimation)
    return d, intrinsics.decimated(settings.decimation)


def _drop_flying_pixels(d: np.ndarray, per_m: float) -> np.ndarray:
    """Zero pixels whose depth differs from a valid 4-neighbour's by more than per_m * z.

    Scaling with z follows the sensor's noise growth. In units the test is scale-free:
    per_m * z_m / scale = per_m * z_units. Missing neighbours (0) are ignored: the max never
    picks them, and the min runs on d - 1, where uint16 wrap-around turns 0 into 65535.
    """
    highest = cv2.dilate(d, _CROSS)
    shifted = d - np.uint16(1)
    lowest = cv2.erode(shifted, _CROSS)
    spread = cv2.max(cv2.subtract(highest, d), cv2.subtract(shifted, lowest))  # saturating
    threshold = cv2.multiply(d, (per_m, 0.0, 0.0, 0.0), dtype=cv2.CV_16U)
    return cv2.bitwise_and(d, d, mask=cv2.compare(spread, threshold, cv2.CMP_LE))


def _decimate_nearest(d: np.ndarray, factor: int) -> np.ndarray:
    """The nearest valid depth of each factor x factor block (0 if the block has none).

    As above, the minimum runs on d - 1 so that missing pixels (0 -> 65535) never win.
    """
    h, w = (d.shape[0] // factor) * factor, (d.shape[1] // factor) * factor
    shifted = d[:h, :w] - np.uint16(1)
    kernel = np.ones((factor, factor), np.uint8)
    # Anchor (0, 0): each output pixel is the minimum of the block to its lower right.
    blocks = cv2.erode(shifted, kernel, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    return blocks[::factor, ::factor] + np.uint16(1)


@lru_cache(maxsize=8)
def _ray_table(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """x/z and y/z of every pixel's ray, flattened row-major; computed once per intrinsics."""
    u = (np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy
    x_over_z = np.tile(u, intrinsics.height).astype(np.float32)
    y_over_z = np.repeat(v, intrinsics.width).astype(np.float32)
    x_over_z.flags.writeable = False
    y_over_z.flags.writeable = False
    return x_over_z, y_over_z


def back_project(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N, 3) float32 points in the camera optical frame (x right, y down, z forward), metres,
    one per pixel with a depth, in row-major pixel order.

    float32 halves the memory traffic of the per-point steps; at the depths and distances
    from the EKF origin we fly, its error (< 0.1 mm) is far below a voxel.
    """
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise FrameError(f"depth {depth.shape} does not match intrinsics "
                         f"{intrinsics.height}x{intrinsics.width}")
    flat = depth.reshape(-1)
    valid = flat != 0
    x_over_z, y_over_z = _ray_table(intrinsics)
    z = flat[valid].astype(np.float32)
    z *= np.float32(intrinsics.depth_scale_m)
    return np.stack([x_over_z[valid] * z, y_over_z[valid] * z, z], axis=1)


def to_world(points_cam: np.ndarray, camera_to_world: Pose) -> np.ndarray:
    """Camera-frame points -> world NED, in the points' float type.

    cv2.transform rather than Pose.apply's matmul: a (N, 3) @ (3, 3) goes to multi-threaded
    BLAS, which took ~30 ms instead of ~1 ms here when the other core was busy.
    """
    return _apply(camera_to_world, points_cam)


def _apply(pose: Pose, points: np.ndarray) -> np.ndarray:
    """pose.apply in the points' own float type (float32 or float64)."""
    dtype = np.float32 if points.dtype == np.float32 else np.float64
    if len(points) == 0:
        return np.empty((0, 3), dtype=dtype)
    matrix = np.hstack([pose.rotation, np.reshape(pose.translation, (3, 1))]).astype(dtype)
    src = np.ascontiguousarray(points, dtype=dtype).reshape(-1, 1, 3)
    return cv2.transform(src, matrix).reshape(-1, 3)


def drop_airframe(points_world: np.ndarray, body_to_world: Pose,
                  half_extents: tuple[float, float, float]) -> np.ndarray:
    """The points outside the box of `half_extents` (body FRD) around the body origin: the
    vehicle's own arms, legs and propellers must not become obstacles."""
    return points_world[_outside_box(points_world, body_to_world, half_extents)]


def _outside_box(points_world: np.ndarray, body_to_world: Pose,
                 half_extents: tuple[float, float, float]) -> np.ndarray:
    points_body = _apply(body_to_world.inverse(), points_world)
    return np.any(np.abs(points_body) > np.asarray(half_extents, dtype=float), axis=1)


def voxel_centres(points: np.ndarray, voxel_m: float, min_points: int) -> np.ndarray:
    """(M, 3) centres of the voxels holding at least `min_points` of `points`.

    Voxel k spans [k, k + 1) * voxel_m on each axis, as OctoMap's keys do (floor of
    coordinate * (1 / resolution)); its centre (k + 0.5) * voxel_m is the one OctoMap uses,
    so inserting the centres with discretize=True lands each on its own voxel.
    """
    return _voxel_hash(points, voxel_m, min_points)[0]


def _voxel_hash(points: np.ndarray, voxel_m: float,
                min_points: int) -> tuple[np.ndarray, int]:
    """(centres, number of points in the voxels kept)."""
    if len(points) == 0:
        return np.empty((0, 3)), 0
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    # Multiplying by 1 / resolution, as OctoMap's coordToKey does, gives the same cells.
    scaled = points * points.dtype.type(1.0 / voxel_m)
    np.floor(scaled, out=scaled)
    cells = scaled.astype(np.int64)
    cells += _KEY_OFFSET
    if cells.min() < 0 or cells.max() > _KEY_MASK:  # beyond +-105 km: a broken pose
        cells = cells[np.all((cells >= 0) & (cells <= _KEY_MASK), axis=1)]
    cells[:, 0] <<= 2 * _KEY_BITS
    cells[:, 1] <<= _KEY_BITS
    keys = cells[:, 0] | cells[:, 1] | cells[:, 2]
    # return_counts also makes np.unique sort instead of hashing: several times faster here.
    unique, counts = np.unique(keys, return_counts=True)
    full = counts >= min_points
    kept = unique[full]
    out = np.empty((kept.size, 3), dtype=np.int64)
    out[:, 0] = kept >> (2 * _KEY_BITS)
    out[:, 1] = (kept >> _KEY_BITS) & _KEY_MASK
    out[:, 2] = kept & _KEY_MASK
    return (out - _KEY_OFFSET + 0.5) * voxel_m, int(counts[full].sum())


def process(frame: DepthFrame, camera_to_world: Pose, body_to_world: Pose,
            settings: FilterSettings) -> FilterResult:
    """The whole chain for one frame: depth image -> occupied voxel centres in world NED.

    `camera_to_world` is body_to_world composed with the camera mount, at the frame's time.
    A frame with no usable depth (all zero, all beyond range) gives an empty result.
    """
    started = time.perf_counter()
    origin = np.asarray(camera_to_world.translation, dtype=float).copy()
    raw_points = cv2.countNonZero(frame.depth)
    depth, intrinsics = filter_depth(frame.depth, settings, frame.intrinsics)
    points_cam = back_project(depth, intrinsics)
    points = to_world(points_cam, camera_to_world)
    keep = np.ones(len(points), dtype=bool)
    if -float(body_to_world.translation[2]) <= settings.ground_near_m:
        # NED, ground at the EKF origin's height (the take-off pad): down >= -clearance.
        keep &= points[:, 2] < -settings.ground_clearance_m
    if any(settings.airframe_box_m):
        # Only points near the camera can be inside the box: test those alone.
        camera_in_body = body_to_world.rotation.T @ (origin - body_to_world.translation)
        reach = float(np.linalg.norm(camera_in_body) + np.linalg.norm(settings.airframe_box_m))
        near = np.flatnonzero(points_cam[:, 2] <= reach)
        if near.size:
            keep[near] &= _outside_box(points[near], body_to_world, settings.airframe_box_m)
    range_sq = np.einsum("ij,ij->i", points_cam, points_cam)
    beyond = range_sq > settings.max_depth_m ** 2
    free = np.empty((0, 3))
    if beyond.any():
        far_keep = keep & beyond
        keep &= ~beyond
        scale = settings.carve_radius_m / np.sqrt(range_sq[far_keep])
        cut = origin + (points[far_keep] - origin) * scale[:, None]
        free = _voxel_hash(cut, settings.voxel_m, settings.min_points_per_voxel)[0]
    kept = points[keep] if not keep.all() else points
    centres, kept_points = _voxel_hash(kept, settings.voxel_m, settings.min_points_per_voxel)
    open_ends = _no_return_ends(frame, settings, camera_to_world, origin)
    return FilterResult(centres, origin, int(raw_points), kept_points,
                        (time.perf_counter() - started) * 1000.0, free, open_ends)


def _no_return_ends(frame: DepthFrame, settings: FilterSettings, camera_to_world: Pose,
                    origin: np.ndarray) -> np.ndarray:
    """One point per voxel at `no_return_free_m` along every ray of a large no-depth patch
    (isolated dropouts are eroded away)."""
    if settings.no_return_free_m <= 0:
        return np.empty((0, 3))
    empty = (frame.depth == 0).astype(np.uint8)
    k = settings.decimation
    if k > 1:
        # As in _decimate_nearest: whole blocks only (a remainder is cropped, as the
        # decimated intrinsics have it), each pixel the minimum of the block to its lower right.
        h, w = (empty.shape[0] // k) * k, (empty.shape[1] // k) * k
        empty = cv2.erode(empty[:h, :w], np.ones((k, k), np.uint8), anchor=(0, 0),
                          borderType=cv2.BORDER_REPLICATE)[::k, ::k]
    patch = settings.no_return_patch_px
    empty = cv2.erode(empty, np.ones((patch, patch), np.uint8))
    if not empty.any():
        return np.empty((0, 3))
    intrinsics = frame.intrinsics.decimated(k)
    x_over_z, y_over_z = _ray_table(intrinsics)
    flat = empty.reshape(-1).astype(bool)
    rays = np.stack([x_over_z[flat], y_over_z[flat], np.ones(int(flat.sum()), np.float32)],
                    axis=1)
    rays *= (np.float32(settings.no_return_free_m + settings.voxel_m)
             / np.linalg.norm(rays, axis=1))[:, None]
    ends = to_world(rays, camera_to_world)
    return _voxel_hash(ends, settings.voxel_m, 1)[0]
