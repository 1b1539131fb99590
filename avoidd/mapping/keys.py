"""Voxel grid arithmetic in numpy, on the same grid as octomap's keys.

octomap puts voxel k (per axis) over [k * res, (k + 1) * res); its key is k + 2**15.
"""

from __future__ import annotations

import math

import numpy as np

TREE_DEPTH = 16


def box_key_range(lo: np.ndarray, hi: np.ndarray,
                  resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive voxel index range of every voxel that touches the closed box [lo, hi].

    Touching counts, so a query over it is conservative against exact geometry (fcl).
    """
    k_lo = np.ceil(np.asarray(lo, float) / resolution_m).astype(np.int64) - 1
    k_hi = np.floor(np.asarray(hi, float) / resolution_m).astype(np.int64)
    return k_lo, k_hi


def box_voxel_centres(lo: np.ndarray, hi: np.ndarray, resolution_m: float) -> np.ndarray:
    """(M, 3) centres of the voxels touching the closed box [lo, hi]."""
    k_lo, k_hi = box_key_range(lo, hi, resolution_m)
    axes = [np.arange(a, b + 1) for a, b in zip(k_lo, k_hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return (grid + 0.5) * resolution_m


def cube_centres(center: np.ndarray, size_m: float, resolution_m: float) -> np.ndarray:
    """Centres of the finest voxels inside an octree node of edge `size_m` at `center`."""
    n = max(1, round(size_m / resolution_m))
    offsets = (np.arange(n) + 0.5) * resolution_m - size_m / 2
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), -1).reshape(-1, 3)
    return np.asarray(center, float) + grid


def depth_for_cell(cell_m: float, resolution_m: float) -> int:
    """Tree depth whose nodes are the largest cubes no bigger than `cell_m`."""
    levels = max(0, math.floor(math.log2(max(cell_m / resolution_m, 1.0))))
    return TREE_DEPTH - min(levels, TREE_DEPTH)
