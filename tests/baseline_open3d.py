"""The thesis's point-cloud chain in open3d, kept only to measure our filters against.

Pass-through (range limits), voxel grid and statistical outlier removal on the full frame, as
a point-cloud library does it. open3d is imported inside the functions: the daemon on the
drone does not need it (it is in the `sim` extra), and this module is not in the package.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np
import shipped_settings
from synthetic_depth import D435_640, default_scene, noisy_depth, spurious_fraction

from avoidd.geometry import Pose, camera_mount
from avoidd.sensing.filters import FilterSettings, back_project, process, to_world
from avoidd.sensing.frame import DepthFrame, Intrinsics

__all__ = ["compare_on_synthetic", "open3d_baseline"]


def open3d_baseline(depth: np.ndarray, intrinsics: Intrinsics, camera_to_world: Pose, *,
                    min_depth_m: float = 0.3, max_depth_m: float = 5.0, voxel_m: float = 0.1,
                    nb_neighbors: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """(M, 3) world points: range limits, open3d voxel_down_sample, remove_statistical_outliers."""
    import open3d as o3d

    z = depth.astype(np.float64) * intrinsics.depth_scale_m
    passed = np.where((z >= min_depth_m) & (z <= max_depth_m), depth, 0).astype(np.uint16)
    points = to_world(back_project(passed, intrinsics).astype(np.float64), camera_to_world)
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(points, dtype=o3d.core.float64))
    cloud = cloud.voxel_down_sample(voxel_m)
    cloud, _ = cloud.remove_statistical_outliers(nb_neighbors, std_ratio)
    return cloud.point.positions.numpy()


def compare_on_synthetic(seed: int = 0, repeats: int = 20,
                         settings: FilterSettings | None = None) -> dict[str, Any]:
    """Time and score `process` against the open3d baseline on one synthetic noisy frame.

    Spurious = share of output points more than 0.3 m from every true surface.
    """
    settings = settings or shipped_settings.filters()
    depth = noisy_depth(D435_640, seed=seed)
    frame = DepthFrame.checked(depth, D435_640, 0.0, 0)
    body = Pose.from_euler((0.0, 0.0, -3.0), 0.0, 0.0, 0.0)  # 3 m up: no ground filtering
    camera = body.compose(camera_mount((0.0, 0.0, 0.0)))
    scene = default_scene()
    world_to_camera = camera.inverse()

    ours_ms, base_ms = [], []
    for _ in range(repeats):
        result = process(frame, camera, body, settings)
        ours_ms.append(result.ms)
        started = time.perf_counter()
        base = open3d_baseline(depth, D435_640, camera, min_depth_m=settings.min_depth_m,
                               max_depth_m=settings.max_depth_m, voxel_m=settings.voxel_m)
        base_ms.append((time.perf_counter() - started) * 1000.0)
    raw = back_project(depth, D435_640).astype(np.float64)
    return {
        "ours_ms_median": statistics.median(ours_ms),
        "open3d_ms_median": statistics.median(base_ms),
        "ours_points": len(result.points_world),
        "open3d_points": len(base),
        "ours_spurious": spurious_fraction(world_to_camera.apply(result.points_world), scene),
        "open3d_spurious": spurious_fraction(world_to_camera.apply(base), scene),
        "raw_spurious": spurious_fraction(raw, scene),
    }
