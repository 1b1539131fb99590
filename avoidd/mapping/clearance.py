"""How far the vehicle is from the nearest obstacle in its map, for the GCS (AVD_CLEAR).

Obstacles count within a slab `half_height_m` above and below the vehicle, as for the
OBSTACLE_DISTANCE sectors: the ground and the ceiling do not, or the value would be the
altitude for most of a flight. Only the leaves in a box around the vehicle are walked, a
small box first: a voxel found within a box's half width is nearer than anything outside
the box, so the large box is walked only when the small one holds nothing near enough.
Measured in flight in memory: a median of 5 to 7 ms a call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import octomap

from avoidd.mapping.keys import cube_centres

__all__ = ["clearance_m"]

_FIRST_BOX_M = 1.5  # half width of the first box walked


def clearance_m(tree: octomap.OcTree, position: Sequence[float], reach_m: float,
                half_height_m: float) -> float:
    """Distance from `position` (NED) to the nearest occupied voxel's surface (0 inside
    one) among those whose centres are within `half_height_m` of its height; inf when none
    is within `reach_m`; NaN for a position that is not finite."""
    p = np.asarray(position, float)
    if not np.all(np.isfinite(p)):
        return math.nan
    for half in sorted({min(_FIRST_BOX_M, reach_m), reach_m}):
        nearest = _nearest_in_box(tree, p, half, min(half, half_height_m))
        if nearest <= half:
            return nearest
    return math.inf


def _nearest_in_box(tree: octomap.OcTree, p: np.ndarray, half: float,
                    half_height: float) -> float:
    """Nearest occupied voxel in the box; a merged (pruned) leaf counts by its voxels, so
    one that reaches into the slab from below counts by the part inside."""
    resolution = tree.getResolution()
    extent = np.array([half, half, half_height])
    centres = []
    for leaf in tree.begin_leafs_bbx(p - extent, p + extent):
        if not tree.isNodeOccupied(leaf):
            continue
        size, c = leaf.getSize(), np.asarray(leaf.getCoordinate(), float)
        centres.append(c[None, :] if size < 1.5 * resolution
                       else cube_centres(c, size, resolution))
    if not centres:
        return math.inf
    pts = np.concatenate(centres)
    pts = pts[np.abs(pts[:, 2] - p[2]) <= half_height + 1e-9]
    if not len(pts):
        return math.inf
    gap = np.maximum(np.abs(pts - p) - resolution / 2.0, 0.0)
    return float(np.min(np.linalg.norm(gap, axis=1)))
