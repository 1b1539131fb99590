"""The local occupancy map: an OctoMap in the world frame (local NED), rolled with the vehicle.

Clearing of moving obstacles is OctoMap's own sensor model: every ray adds a miss to the
voxels it crosses and a hit to its endpoint, so a voxel that an obstacle has left turns free
after `MapSettings.misses_to_clear` frames that see through it (9, 0.3 s at 30 Hz), a wall
that keeps being hit stays occupied, and nothing outside the rays changes.

That only holds while the live tree keeps its probabilities. octomap's `writeBinary()` first
runs `toMaxLikelihood()`, which snaps every occupied voxel back to the clamping maximum and
every free one to the minimum: called on the live tree at 5 Hz with 30 Hz frames, a
voxel gets 6 misses between snapshots where it needs 9, so an obstacle that moved away never
clears, and one that steps into saturated free space (it needs 3 hits) may never appear.
Snapshots are therefore written from a copy, and frames are inserted with `lazy_eval=False`,
which prunes the tree as it goes (the binding has no `prune()`; a lazily built tree grew 3x).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import octomap

from avoidd.mapping.keys import box_key_range, depth_for_cell
from avoidd.mapping.leaves import occupied_centres
from avoidd.mapping.occupancy import Occupancy
from avoidd.mapping.settings import MapSettings
from avoidd.mapping.snapshot import MapExport, MapSnapshot
from avoidd.mapping.window import delete_outside

# Window cells are deleted whole: 1.6 m cubes at 0.1 m resolution.
_WINDOW_CELL_M = 1.6
# Bytes of an inner node's array of 8 child pointers, as octomap's memoryUsage() counts.
_CHILD_ARRAY_BYTES = 64
# Weight of the newest frame interval in the rate estimate behind `clear_time_s`.
_RATE_EMA = 0.1
# A log-odds update far below any clamping minimum: the voxel ends clamped free.
_FREE_LOG_ODDS = -50.0


@dataclass(frozen=True)
class InsertStats:
    """Cost of one `insert`: wall time and points inserted. (Counting leaves costs about
    1 ms, so it is left to `num_leaves` when someone asks.)"""

    ms: float
    points: int


class LocalMap:
    """Occupancy octree around the vehicle, in world NED metres.

    Unknown means never observed (or forgotten outside the rolling window): the planner
    must treat it as not free.
    """

    def __init__(self, settings: MapSettings, center_world: np.ndarray | None = None) -> None:
        self.settings = settings
        s = self.settings
        self._tree = octomap.OcTree(s.resolution_m)
        self._tree.setProbHit(s.prob_hit)
        self._tree.setProbMiss(s.prob_miss)
        self._tree.setClampingThresMin(s.clamping_min)
        self._tree.setClampingThresMax(s.clamping_max)
        self._half_window = np.asarray(s.window_m, float) / 2
        self._cell_depth = depth_for_cell(_WINDOW_CELL_M, s.resolution_m)
        self._recenter_step_m = _WINDOW_CELL_M / 2
        self._center = np.zeros(3) if center_world is None else np.asarray(center_world, float)
        self._pass_center: np.ndarray | None = None
        self._last_insert_s: float | None = None
        self._frame_interval_s: float | None = None

    @property
    def tree(self) -> octomap.OcTree:
        """The live octree; writing it with `writeBinary()` corrupts it (see the module)."""
        return self._tree

    def insert(self, points_world: np.ndarray, origin_world: np.ndarray,
               now_s: float) -> InsertStats:
        """Cast rays from the camera origin to each point: free along them, hit at the end.

        Points beyond `max_range_m` only carve free space up to that range. Non-finite
        points are dropped. `now_s` (the frame's time) feeds `clear_time_s`.
        """
        start = time.perf_counter()
        self._track_rate(now_s)
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        pts = np.ascontiguousarray(pts[np.isfinite(pts).all(axis=1)])
        origin = np.asarray(origin_world, dtype=np.float64).reshape(3)
        if len(pts):
            self._tree.insertPointCloud(pts, origin, maxrange=self.settings.max_range_m,
                                        lazy_eval=False, discretize=True)
        return InsertStats((time.perf_counter() - start) * 1e3, len(pts))

    def insert_free(self, ends_world: np.ndarray, origin_world: np.ndarray,
                    range_m: float) -> None:
        """Carve free space from the origin toward each end, up to `range_m` only (the ends
        lie beyond it, so none is marked occupied)."""
        ends = np.ascontiguousarray(np.asarray(ends_world, dtype=np.float64).reshape(-1, 3))
        if len(ends):
            origin = np.asarray(origin_world, dtype=np.float64).reshape(3)
            self._tree.insertPointCloud(ends, origin, maxrange=range_m, lazy_eval=False,
                                        discretize=True)

    def clear_vehicle_box(self, center_world: np.ndarray) -> None:
        """Mark the unknown voxels of `settings.vehicle_clear_half_m` around the vehicle free:
        the camera never sees the space beside and under its own airframe, yet the vehicle
        itself proves nothing is there, and a planner must be able to start from it. Voxels
        seen occupied are left to the rays: the box is wider than the airframe and sits on
        the position estimate, so a vehicle flying 0.1 m from a pole, or a noisy estimate,
        would erase the pole (what moved away is carved by the rays that see through it)."""
        half = self.settings.vehicle_clear_half_m
        if half is None:
            return
        res = self.settings.resolution_m
        c = np.asarray(center_world, float).reshape(3)
        lo = np.floor((c - np.asarray(half)) / res)
        hi = np.floor((c + np.asarray(half)) / res)
        axes = [(np.arange(a, b + 1) + 0.5) * res for a, b in zip(lo, hi)]
        cells = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        cells = np.ascontiguousarray(cells)
        unknown = cells[self._tree.getLabels(cells) == Occupancy.UNKNOWN]
        self._tree.updateNodes(np.ascontiguousarray(unknown), _FREE_LOG_ODDS)

    def _track_rate(self, now_s: float) -> None:
        if self._last_insert_s is not None and now_s > self._last_insert_s:
            dt = now_s - self._last_insert_s
            prev = self._frame_interval_s
            self._frame_interval_s = dt if prev is None else prev + _RATE_EMA * (dt - prev)
        self._last_insert_s = now_s

    @property
    def clear_time_s(self) -> float | None:
        """How long a moving obstacle's voxels take to clear at the recent frame rate, when
        every frame sees through them; compare with `settings.dynamic_clear_s`."""
        if self._frame_interval_s is None:
            return None
        return self.settings.misses_to_clear * self._frame_interval_s

    def recenter(self, center_world: np.ndarray) -> int:
        """Follow the vehicle: forget what lies outside the window around it.

        Nothing within the window around `center_world` is deleted. The pass runs only after
        the vehicle moved `_WINDOW_CELL_M / 2` since the last one (so it is free while
        hovering) and then deletes whole cells beyond the window grown by that step.
        Returns the cells deleted.
        """
        self._center = np.asarray(center_world, float).reshape(3)
        if (self._pass_center is not None
                and np.max(np.abs(self._center - self._pass_center)) < self._recenter_step_m):
            return 0
        self._pass_center = self._center.copy()
        reach = self._half_window + self._recenter_step_m
        return delete_outside(self._tree, self._center - reach, self._center + reach,
                              self._cell_depth)

    def state_at(self, point: np.ndarray) -> Occupancy:
        """State of the voxel containing `point`; UNKNOWN if it was never observed."""
        try:
            node = self._tree.search(np.asarray(point, dtype=np.float64).reshape(3))
            occupied = self._tree.isNodeOccupied(node)
        except octomap.NullPointerException:
            return Occupancy.UNKNOWN
        return Occupancy.OCCUPIED if occupied else Occupancy.FREE

    def state_of_box(self, center: np.ndarray, half_extents: np.ndarray) -> Occupancy:
        """State of an axis-aligned box: OCCUPIED if any voxel touching it is occupied,
        else UNKNOWN if any is unknown, else FREE (every voxel touching it seen free).

        Walks the leaves in the box (few where free space is pruned, and it stops at the
        first occupied one) and counts the voxels they cover against the box's voxels.
        """
        c = np.asarray(center, float)
        h = np.asarray(half_extents, float)
        res = self.settings.resolution_m
        k_lo, k_hi = box_key_range(c - h, c + h, res)
        lo, hi = (k_lo + 0.5) * res, (k_hi + 0.5) * res
        (ax, ay, az), (bx, by, bz) = k_lo.tolist(), k_hi.tolist()
        needed = (bx - ax + 1) * (by - ay + 1) * (bz - az + 1)
        known = 0
        tree = self._tree
        for leaf in tree.begin_leafs_bbx(lo, hi):
            if tree.isNodeOccupied(leaf):
                return Occupancy.OCCUPIED
            n = round(leaf.getSize() / res)
            half = n * res / 2
            x0 = round((leaf.getX() - half) / res)
            y0 = round((leaf.getY() - half) / res)
            z0 = round((leaf.getZ() - half) / res)
            known += (max(0, min(x0 + n - 1, bx) - max(x0, ax) + 1)
                      * max(0, min(y0 + n - 1, by) - max(y0, ay) + 1)
                      * max(0, min(z0 + n - 1, bz) - max(z0, az) + 1))
        return Occupancy.FREE if known >= needed else Occupancy.UNKNOWN

    def occupied_centres(self, bbox_min: np.ndarray | None = None,
                         bbox_max: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) centres of the occupied finest voxels (inside the box if one is given),
        sorted. For plots and tests: it walks the leaves in Python, ~20 ms per 200k."""
        return occupied_centres(self._tree, self.settings.resolution_m, bbox_min, bbox_max)

    @property
    def num_leaves(self) -> int:
        return self._tree.getNumLeafNodes()

    @property
    def memory_bytes(self) -> int:
        """Bytes held by the tree's nodes, counted (octomap's `memoryUsage()` overstates
        after the window deletes whole subtrees)."""
        nodes = self._tree.calcNumNodes()
        inner = nodes - self._tree.getNumLeafNodes()
        return nodes * self._tree.memoryUsageNode() + inner * _CHILD_ARRAY_BYTES

    @property
    def bbox(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The rolling window around the last `recenter` position (min and max corners)."""
        lo, hi = self._center - self._half_window, self._center + self._half_window
        return tuple(map(float, lo)), tuple(map(float, hi))

    def export(self, now_s: float) -> MapExport:
        """The tree with its probabilities, cheap to take; see MapExport."""
        return MapExport(self._tree.write(), self.settings.resolution_m, now_s,
                         self.num_leaves, self.bbox, seen_t_s=self._last_insert_s)

    def snapshot(self, now_s: float) -> MapSnapshot:
        """A `writeBinary()` image for the planner, written from a copy of the tree so the
        live probabilities survive (see the module docstring)."""
        return self.export(now_s).snapshot()
