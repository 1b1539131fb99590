"""Synthetic depth frames for the map tests: a pinhole camera ray-cast against boxes in NED.

The camera looks along the world yaw direction, level; what it returns is what the perception
pipeline hands the map: the hit points reduced to one point per voxel (voxel centres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shipped_settings


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in world NED: `lo` and `hi` corners in metres."""

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def around(cls, center: tuple[float, float, float],
               size: tuple[float, float, float]) -> Box:
        c, h = np.asarray(center, float), np.asarray(size, float) / 2
        return cls(c - h, c + h)


def wall_x(x_m: float, thickness_m: float = 0.2, half_width_m: float = 6.0,
           top_m: float = -4.0, bottom_m: float = 0.0) -> Box:
    """A wall across the north axis, its face towards the camera at x = `x_m`."""
    return Box(np.array([x_m, -half_width_m, top_m]),
               np.array([x_m + thickness_m, half_width_m, bottom_m]))


def ray_directions(yaw_rad: float = 0.0, hfov_deg: float = 87.0, vfov_deg: float = 58.0,
                   cols: int = 96, rows: int = 64) -> np.ndarray:
    """(rows*cols, 3) unit ray directions in world NED for a level camera turned by yaw."""
    u = np.tan(math.radians(hfov_deg) / 2) * np.linspace(-1, 1, cols)
    v = np.tan(math.radians(vfov_deg) / 2) * np.linspace(-1, 1, rows)
    uu, vv = np.meshgrid(u, v)
    fwd = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    right = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    down = np.array([0.0, 0.0, 1.0])
    d = fwd + uu.reshape(-1, 1) * right + vv.reshape(-1, 1) * down
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def cast(origin: np.ndarray, dirs: np.ndarray, boxes: list[Box],
         sensor_range_m: float = 10.0) -> np.ndarray:
    """Nearest hit of each ray on the boxes (slab test); rays with no hit in range are dropped."""
    o = np.asarray(origin, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        best = np.full(len(dirs), np.inf)
        for b in boxes:
            t1, t2 = (b.lo - o) * inv, (b.hi - o) * inv
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (near <= far) & (near > 0)
            best = np.where(hit & (near < best), near, best)
    keep = best <= sensor_range_m
    return o + dirs[keep] * best[keep, None]


def voxel_centres(points: np.ndarray, resolution_m: float = 0.1) -> np.ndarray:
    """One point per voxel, at its centre, as the perception pipeline's voxel filter gives."""
    k = np.floor(points / resolution_m).astype(np.int64) + (1 << 20)
    packed = np.unique((k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2])
    mask = (1 << 21) - 1
    keys = np.stack([packed >> 42, (packed >> 21) & mask, packed & mask], axis=1) - (1 << 20)
    return (keys + 0.5) * resolution_m


def frame(origin: np.ndarray, boxes: list[Box], yaw_rad: float = 0.0,
          resolution_m: float = 0.1, sensor_range_m: float = 10.0) -> np.ndarray:
    """A voxel-filtered synthetic depth frame from a camera at `origin`."""
    return voxel_centres(cast(origin, ray_directions(yaw_rad), boxes, sensor_range_m),
                         resolution_m)


def walking_person(t_s: float, start_y_m: float, speed_mps: float, x_m: float,
                   height_m: float = 1.8, ground_z_m: float = 0.0) -> Box:
    """The 0.5 x 0.5 x `height_m` person, walking east along y at `speed_mps`."""
    y = start_y_m + speed_mps * t_s
    return Box.around((x_m, y, ground_z_m - height_m / 2), (0.5, 0.5, height_m))


FLOOR = Box(np.array([-10.0, -10.0, 0.03]), np.array([10.0, 10.0, 0.2]))


def crossing_frames(sensor: np.ndarray, n: int = 20):
    """(points, origin, t) of a short scene: a person crosses between a pillar and a wall
    4 m ahead while the camera creeps north at 1.5 m/s."""
    pillar = Box.around((2.03, 0.8, -1.0), (0.4, 0.4, 2.0))
    for i in range(n):
        t = i / 30
        pos = sensor + [0.05 * i, 0.0, 0.0]
        person = walking_person(t, start_y_m=-1.0, speed_mps=1.2, x_m=2.5)
        yield frame(pos, [wall_x(4.03), FLOOR, pillar, person]), pos, t


def crossing_map(sensor):
    """A LocalMap after the whole crossing scene, seen from `sensor`."""
    from avoidd.mapping.local_map import LocalMap

    m = LocalMap(shipped_settings.local_map(), center_world=sensor)
    for pts, pos, t in crossing_frames(sensor):
        m.insert(pts, pos, t)
    return m
