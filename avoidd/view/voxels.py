"""The occupied voxels the live view shows: the nearest ones around the vehicle, taken from a
map export in the perception process (where the map is made), so the setpoint loop's
process never spends the few ms of parsing a whole map on the view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avoidd.geometry import NED
from avoidd.mapping.leaves_stream import parse_leaves
from avoidd.mapping.snapshot import MapExport


@dataclass(frozen=True, eq=False)
class NearVoxels:
    """Centres (N, 3) in NED, nearest to the vehicle first, of the map taken at `t_s`."""

    t_s: float
    centres: np.ndarray


def near_voxels(export: MapExport, here: NED, radius_m: float, limit: int) -> np.ndarray:
    """Centres (N, 3) of the map's occupied leaves within `radius_m` of `here`, the nearest
    `limit` of them, nearest first (so a shorter message keeps the nearest). A merged leaf
    (a block of voxels all occupied) is shown by its centre: the view needs the obstacle's
    place, not every voxel of it. numpy only (see avoidd.mapping.leaves_stream)."""
    leaves = parse_leaves(export)
    occupied = leaves.occupied
    first, size = leaves.first[occupied], leaves.size[occupied]
    centres = (first + size[:, None] / 2.0) * export.resolution_m
    d2 = np.sum((centres - np.asarray(here, dtype=float)) ** 2, axis=1)
    keep = np.flatnonzero(d2 <= radius_m * radius_m)
    if len(keep) > limit:
        keep = keep[np.argpartition(d2[keep], limit - 1)[:limit]]
    keep = keep[np.argsort(d2[keep], kind="stable")]
    return centres[keep]
