"""Dilation of boolean voxel grids: where a drone box (or the upright cylinder a box of any
yaw sweeps) centred in a cell would touch a True voxel. The collision world
(avoidd.planning.collision) builds its grids with these, once per map update; separable
windows keep a dilation a few array passes, whatever the box's size."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def reach_cells(half_extents: np.ndarray, res: float) -> np.ndarray:
    """Voxels a box centred anywhere in a cell can touch lie within this many cells."""
    return np.floor(half_extents / res + 1e-9).astype(np.int64) + 1


def window_any(x: np.ndarray, width: int, axis: int) -> np.ndarray:
    """out[i] = any(x[i:i + width]) along `axis` (the axis shrinks by width - 1), by doubling
    windows: log2(width) ORs instead of width."""

    def part(a: np.ndarray, start: int, stop: int | None) -> np.ndarray:
        index = [slice(None)] * a.ndim
        index[axis] = slice(start, stop)
        return a[tuple(index)]

    span = 1
    while 2 * span <= width:
        x = part(x, 0, -span) | part(x, span, None)
        span *= 2
    if span < width:
        d = width - span
        x = part(x, 0, -d) | part(x, d, None)
    return x


def dilate_box(mask: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """True where a box of `reach` cells either side holds a True; the result is 2 * reach
    smaller per axis (only cells whose whole neighbourhood is in `mask`)."""
    for axis, r in enumerate(reach):
        if r > 0:
            mask = window_any(mask, 2 * int(r) + 1, axis)
    return mask


@lru_cache(maxsize=32)
def disc_rectangles(radius_cells: float, reach: int) -> tuple[tuple[int, int], ...]:
    """The voxels a disc of `radius_cells` centred anywhere in a cell can touch, as a union
    of centred rectangles (half widths across x and y): offset (i, j) is touched when the
    gap between the cell and that voxel, max(0, |i| - 1) and max(0, |j| - 1) cells, is
    within the radius. Each rectangle dilates in two separable passes."""
    def gap(k: int) -> int:
        return max(0, k - 1)

    widths = [max(j for j in range(reach + 1)
                  if gap(i) ** 2 + gap(j) ** 2 <= radius_cells ** 2 + 1e-9)
              for i in range(reach + 1)]
    return tuple((i, w) for i, w in enumerate(widths)
                 if i == reach or widths[i + 1] < w)


def dilate_round(mask: np.ndarray, radius_cells: float, reach: np.ndarray) -> np.ndarray:
    """As `dilate_box` for an upright cylinder of `radius_cells` across and `reach[2]`
    cells up and down (reach[0] == reach[1] cells across bound the disc): the footprint of
    a box that may take any yaw, without the square's corners (a cell less reach on the
    diagonal, 0.14 m at 45 degrees, for the default drone box)."""
    r, rz = int(reach[0]), int(reach[2])
    if rz > 0:
        mask = window_any(mask, 2 * rz + 1, 2)
    n0, n1 = mask.shape[0] - 2 * r, mask.shape[1] - 2 * r
    out = np.zeros((n0, n1, mask.shape[2]), dtype=bool)
    for a, w in disc_rectangles(radius_cells, r):
        part = window_any(window_any(mask, 2 * a + 1, 0), 2 * w + 1, 1) if a or w else mask
        out |= part[r - a:r - a + n0, r - w:r - w + n1]
    return out


def dilate26(x: np.ndarray) -> np.ndarray:
    """x grown by one cell to all 26 neighbours."""
    for axis in range(3):
        y = x.copy()
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        y[tuple(a)] |= x[tuple(b)]
        y[tuple(b)] |= x[tuple(a)]
        x = y
    return x
