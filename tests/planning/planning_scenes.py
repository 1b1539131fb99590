"""Maps for the planner tests: hand-built trees and the simulated camera's.

Hand-built trees carve seen-free space with real rays (insertPointCloud, endpoints beyond the
range) and then set obstacles' voxels occupied directly, so unknown space is exactly where
a test wants it.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np
import octomap
import shipped_settings

from avoidd.mapping.snapshot import MapSnapshot
from avoidd.planning.collision import Bounds, CollisionWorld
from avoidd.planning.settings import PlannerSettings
from avoidd.planning.state_box import state_box

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perception"))
from perception_rig import FRAME_S, Rig, shipped_world  # noqa: E402

RES = 0.1
NEAR_M = 3.5
SETTINGS = shipped_settings.planner()
HALF = np.array(SETTINGS.half_extents_yawfree)


def carve(tree: octomap.OcTree, center, radius_m: float = 4.5, rays: int = 40000) -> None:
    """Seen-free ball around `center`: rays that end beyond the range carve free only.
    Evenly spread (Fibonacci) directions leave no unseen voxel inside; random ones do."""
    i = np.arange(rays) + 0.5
    polar, turn = np.arccos(1 - 2 * i / rays), np.pi * (1 + 5 ** 0.5) * i
    d = np.stack([np.cos(turn) * np.sin(polar), np.sin(turn) * np.sin(polar), np.cos(polar)], 1)
    origin = np.asarray(center, float)
    tree.insertPointCloud(origin + 2 * radius_m * d, origin, maxrange=radius_m,
                          lazy_eval=False, discretize=False)


def add_box(tree: octomap.OcTree, lo, hi) -> None:
    """Voxels whose centres lie in [lo, hi], set occupied (the clamping maximum)."""
    k_lo = np.ceil(np.asarray(lo, float) / RES - 0.5).astype(int)
    k_hi = np.floor(np.asarray(hi, float) / RES - 0.5).astype(int)
    axes = [np.arange(a, b + 1) for a, b in zip(k_lo, k_hi)]
    for p in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3):
        tree.updateNode((p + 0.5) * RES, 10.0)


def free_tree(center=(0.0, 0.0, -1.5), radius_m: float = 4.5) -> octomap.OcTree:
    tree = octomap.OcTree(RES)
    carve(tree, center, radius_m)
    return tree


@functools.lru_cache(maxsize=2)
def wall_with_gap(x_m: float = 3.0, gap=(1.5, 3.5)) -> octomap.OcTree:
    """A 0.2 m wall across north at `x_m`, wider and taller than the state box, with a gap
    spanning east `gap`; space is seen around the start and around the goal 6 m north.
    Shared between tests (cached): do not change it."""
    tree = free_tree()
    carve(tree, (6.0, 0.0, -1.5))
    for y0, y1 in ((-11.0, gap[0]), (gap[1], 11.0)):
        add_box(tree, (x_m, y0 + RES / 2, -4.0), (x_m + 0.2, y1 - RES / 2, 0.5))
    return tree


def world_of(tree: octomap.OcTree, start, goal, settings: PlannerSettings = SETTINGS,
             near_center=None, near_m: float = NEAR_M, meter=None) -> CollisionWorld:
    """The collision world a planner gets for a leg start -> goal, the vehicle at start."""
    return CollisionWorld.from_tree(
        tree, resolution_m=RES, bounds=state_box(start, goal, settings),
        half_extents=settings.half_extents_yawfree,
        near_center=start if near_center is None else near_center, near_radius_m=near_m,
        check_step_m=settings.check_step_m, meter=meter)


def snapshot_of(tree: octomap.OcTree) -> MapSnapshot:
    """A writeBinary() snapshot, from a copy (writeBinary changes the tree it writes)."""
    copy = octomap.OcTree.read(tree.write())
    return MapSnapshot(copy.writeBinary(), RES, 0.0, copy.getNumLeafNodes(),
                       ((-10.0, -10.0, -4.0), (10.0, 10.0, 4.0)))


@functools.lru_cache(maxsize=2)
def dense_field_rig(frames: int = 45) -> Rig:
    """The simulated D435 hovering into dense_field (the thesis's clutter), creeping north
    from home at 1.5 m altitude and panning +-35 degrees; ~2.5 s to build."""
    rig = Rig(shipped_world("dense_field"))
    for i in range(frames):
        yaw = 0.6 * np.sin(2 * np.pi * i / frames)
        rig.frame(i * FRAME_S, (1.5 * i / frames, 0.0, -1.5), yaw)
    return rig


DENSE_VEHICLE = (1.5 * 44 / 45, 0.0, -1.5)


def bounds_around(center, size=(20.0, 20.0, 4.0)) -> Bounds:
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    return Bounds(c - h, c + h)
