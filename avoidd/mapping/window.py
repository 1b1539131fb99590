"""Rolling window: drop whole coarse octree cells that lie outside a box.

Deleting coarse nodes (one `deleteNode` per 1.6 m cube at 0.1 m resolution) costs about a
millisecond per pass; deleting leaf by leaf cost 90-210 ms per 2 m flown. octomap does not
count the nodes of a deleted subtree, so `OcTree.size()` and `memoryUsage()` overstate
afterwards: count with `calcNumNodes()` instead.
"""

from __future__ import annotations

import numpy as np
import octomap


def delete_outside(tree: octomap.OcTree, lo: np.ndarray, hi: np.ndarray, depth: int) -> int:
    """Delete every node of `depth` (or shallower leaf) lying entirely outside [lo, hi].

    Cells that straddle the box are kept whole, so nothing inside the box is lost and the
    kept region is the box rounded out to the cell grid. Returns the nodes deleted.
    """
    doomed = []
    for node in tree.begin_leafs(depth):
        half = node.getSize() / 2
        c = node.getCoordinate()
        if np.any(c + half <= lo) or np.any(c - half >= hi):
            doomed.append((c, node.getDepth()))
    for c, d in doomed:
        tree.deleteNode(c, d)
    return len(doomed)
