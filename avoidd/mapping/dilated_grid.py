"""A dense, pre-dilated occupancy grid of the window: a conservative state check in numpy.

Each cell says whether a drone box centred anywhere in it can touch an occupied or unknown
voxel, so checking a state is an array lookup. It cross-checks fcl (which counts unknown as
free) and can stand in for it where fractions of a microsecond per state matter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avoidd.mapping.occupancy import Occupancy
from avoidd.mapping.snapshot import MapSnapshot, octree_from_snapshot


def _dilate(mask: np.ndarray, radius: tuple[int, int, int]) -> np.ndarray:
    """Boolean dilation by a box of (2r+1) cells per axis: one axis at a time, OR of shifted
    slices (r is a few cells, so this beats cumulative sums by 10x). Beyond the edges counts
    as set: outside the window is unknown."""
    out = mask
    for axis, r in enumerate(radius):
        if r == 0:
            continue
        pad = [(0, 0)] * 3
        pad[axis] = (r, r)
        padded = np.pad(out, pad, constant_values=True)
        n = out.shape[axis]
        index = [slice(None)] * 3
        index[axis] = slice(0, n)
        out = padded[tuple(index)].copy()
        for shift in range(1, 2 * r + 1):
            index[axis] = slice(shift, shift + n)
            out |= padded[tuple(index)]
    return out


def _states(snapshot: MapSnapshot, k_lo: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """int8 Occupancy per cell of the grid, from the snapshot's leaves."""
    res = snapshot.resolution_m
    tree = octree_from_snapshot(snapshot)
    states = np.full(shape, Occupancy.UNKNOWN, dtype=np.int8)
    rows = [(leaf.getX(), leaf.getY(), leaf.getZ(), leaf.getSize(), tree.isNodeOccupied(leaf))
            for leaf in tree.begin_leafs()]
    if not rows:
        return states
    leaves = np.array(rows, dtype=np.float64)
    n = np.rint(leaves[:, 3] / res).astype(np.int64)
    first = np.rint((leaves[:, :3] - (n * res / 2)[:, None]) / res).astype(np.int64) - k_lo
    value = np.where(leaves[:, 4] > 0, Occupancy.OCCUPIED, Occupancy.FREE).astype(np.int8)
    dims = np.array(shape)
    unit = n == 1
    f = first[unit]
    inside = np.all((f >= 0) & (f < dims), axis=1)
    states[tuple(f[inside].T)] = value[unit][inside]
    for (i, j, k), size, v in zip(first[~unit], n[~unit], value[~unit]):
        lo = np.maximum([i, j, k], 0)
        hi = np.minimum(np.array([i, j, k]) + size, dims)
        if np.all(hi > lo):
            states[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = v
    return states


@dataclass(frozen=True)
class DilatedGrid:
    """`free[i, j, k]` is True when a box of `half_extents` centred anywhere in cell
    (i, j, k) touches only seen-free voxels; cell (0, 0, 0) starts at `origin`."""

    free: np.ndarray
    origin: np.ndarray
    resolution_m: float
    half_extents: np.ndarray

    @classmethod
    def from_snapshot(cls, snapshot: MapSnapshot, half_extents: np.ndarray) -> DilatedGrid:
        """Grid over the snapshot's window. For a box that may yaw, pass the half extents
        of its bounding box over all yaws: (hypot(hx, hy), hypot(hx, hy), hz)."""
        res = snapshot.resolution_m
        lo, hi = (np.asarray(b, float) for b in snapshot.bbox)
        k_lo = np.floor(lo / res).astype(np.int64)
        shape = tuple(int(v) for v in np.ceil(hi / res).astype(np.int64) - k_lo)
        states = _states(snapshot, k_lo, shape)
        h = np.asarray(half_extents, float)
        # Voxels a box centred anywhere in a cell can touch lie within floor(h/res) + 1 cells.
        radius = tuple(int(r) for r in np.floor(h / res + 1e-6).astype(np.int64) + 1)
        blocked = _dilate(states != Occupancy.FREE, radius)
        return cls(free=~blocked, origin=k_lo * res, resolution_m=res, half_extents=h)

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """Per (N, 3) point: True only if the box there surely touches free voxels alone.
        Outside the grid is not free."""
        p = np.asarray(points, float).reshape(-1, 3)
        idx = np.floor((p - self.origin) / self.resolution_m).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < self.free.shape), axis=1)
        out = np.zeros(len(p), dtype=bool)
        i = idx[inside]
        out[inside] = self.free[i[:, 0], i[:, 1], i[:, 2]]
        return out
