"""What the planner process receives: an immutable, serialised copy of the local map.

`binary` is octomap's `writeBinary()` format (occupied / free / unknown per voxel, no
probabilities): ~2 bits per node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import octomap

from avoidd.mapping.leaves import occupied_centres


@dataclass(frozen=True)
class MapSnapshot:
    """The map at `t_s`; `bbox` is (min corner, max corner) of the rolling window in NED."""

    binary: bytes
    resolution_m: float
    t_s: float
    num_leaves: int
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class MapExport:
    """The live tree with its probabilities (`OcTree.write()`), taken in a few ms: the
    perception process ships this, and whoever plans turns it into a MapSnapshot in its own
    process, so the map's 15-35 ms `writeBinary` never stalls the camera loop. `t_s` is when
    it was taken, `seen_t_s` the newest frame in it (None: none yet): how old what it shows
    is, which a CPU short of time makes much older than the export."""

    data: bytes
    resolution_m: float
    t_s: float
    num_leaves: int
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]
    seen_t_s: float | None = None

    def snapshot(self) -> MapSnapshot:
        """The `writeBinary()` image, written from a copy so no live state is touched."""
        copy = octomap.OcTree.read(self.data)
        return MapSnapshot(binary=copy.writeBinary(), resolution_m=self.resolution_m,
                           t_s=self.t_s, num_leaves=copy.getNumLeafNodes(), bbox=self.bbox)


def octree_from_snapshot(s: MapSnapshot) -> octomap.OcTree:
    """An octomap tree of the snapshot (occupied leaves at the clamping maximum)."""
    tree = octomap.OcTree(s.resolution_m)
    if not tree.readBinary(s.binary):
        raise ValueError("octomap could not read the snapshot")
    return tree


def snapshot_occupied_centres(s: MapSnapshot) -> np.ndarray:
    """(M, 3) occupied voxel centres of a snapshot (see leaves.occupied_centres)."""
    return occupied_centres(octree_from_snapshot(s), s.resolution_m)
