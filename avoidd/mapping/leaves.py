"""Occupied voxels of an OcTree as an array, for plots, tests and reports."""

from __future__ import annotations

import numpy as np
import octomap

from avoidd.mapping.keys import cube_centres


def occupied_centres(tree: octomap.OcTree, resolution_m: float,
                     bbox_min: np.ndarray | None = None,
                     bbox_max: np.ndarray | None = None) -> np.ndarray:
    """(M, 3) centres of the occupied finest voxels, sorted; merged (pruned) leaves are
    expanded into their voxels. Walks the leaves in Python: keep it out of per-frame loops."""
    if (bbox_min is None) != (bbox_max is None):
        raise ValueError("give both bbox_min and bbox_max, or neither")
    boxed = bbox_min is not None
    if boxed:
        lo, hi = np.asarray(bbox_min, float), np.asarray(bbox_max, float)
        leaves = tree.begin_leafs_bbx(lo, hi)
    else:
        leaves = tree.begin_leafs()
    chunks = []
    for leaf in leaves:
        if tree.isNodeOccupied(leaf):
            size = leaf.getSize()
            c = leaf.getCoordinate()
            chunks.append(c[None, :] if size < 1.5 * resolution_m
                          else cube_centres(c, size, resolution_m))
    if not chunks:
        return np.empty((0, 3))
    pts = np.concatenate(chunks)
    if boxed:
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    return pts[np.lexsort(pts.T[::-1])]
