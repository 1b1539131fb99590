"""The leaves of an octomap `OcTree.write()` stream, parsed in numpy alone: what the planner's
collision world rasterises and the mover tracker follows, once per map update (octomap's
Python getters alone would cost several times as long on a large map). For a few leaves in
plots and tests, walking the tree (avoidd.mapping.leaves) is simpler."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from avoidd.mapping.snapshot import MapExport

# Where an OcTree stream's header ends and its node data starts (octomap's write()).
OT_DATA_MARKER = b"\ndata\n"
_OT_HEADER = b"# Octomap OcTree file"
_RECORD = np.dtype([("v", "<f4"), ("m", "u1")])
_KEY_ORIGIN = 1 << 15  # octomap's key of voxel index 0
_POPCOUNT = np.array([bin(m).count("1") for m in range(256)], dtype=np.int64)
_NTH_BIT = np.array([([b for b in range(8) if m >> b & 1] + [0] * 8)[:8] for m in range(256)],
                    dtype=np.int64)
_PACKED_BIT = np.array([(b & 1) << 32 | (b >> 1 & 1) << 16 | (b >> 2 & 1) for b in range(8)],
                       dtype=np.int64)
# Leaves this many voxels wide or more are rasterised by slicing, smaller ones by index.
_SLICE_FROM = 8


@lru_cache(maxsize=32)
def _cube_offsets(n: int, shape: tuple[int, ...]) -> np.ndarray:
    """Flat offsets of the voxels of an n-voxel cube in a C-ordered grid of `shape`."""
    k = np.arange(n)
    return ((k[:, None, None] * shape[1] + k[None, :, None]) * shape[2]
            + k[None, None, :]).reshape(-1)


def stream_leaves(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leaves of an `OcTree.write()` stream, in numpy alone: first voxel index (M, 3), edge
    in voxels (M,) and log-odds (M,).

    The stream is the tree in pre-order, 5 bytes a node: float32 log-odds, then a byte whose
    bit i says child i exists. Fixed-size records parse as one array: a node's subtree ends
    where the count of pending child slots first drops below its own, its children follow
    each other from there, and depths and keys add up along parents by pointer jumping
    (depth <= 16). ~5 ms for 60k nodes, where octomap's Python getters take ~20 ms.
    """
    at = data.find(OT_DATA_MARKER)
    if at < 0 or not data.startswith(_OT_HEADER) or b"\nid OcTree\n" not in data[:at + 1]:
        raise ValueError("not an octomap OcTree.write() stream")
    rec = np.frombuffer(data, dtype=_RECORD, offset=at + len(OT_DATA_MARKER))
    n = len(rec)
    if n == 0:
        return np.empty((0, 3), np.int64), np.empty(0, np.int64), np.empty(0, np.float32)
    mask = rec["m"]
    c = _POPCOUNT[mask]
    pending = np.empty(n + 1, np.int64)
    pending[0] = 0
    np.cumsum(c - 1, out=pending[1:])
    pending += 1
    if pending[-1] != 0 or np.any(pending[:-1] < 1):
        raise ValueError("truncated or corrupt octree stream")
    inner = np.flatnonzero(c)
    if not len(inner):  # the whole tree is one leaf
        return np.full((1, 3), -_KEY_ORIGIN), np.array([1 << 16]), rec["v"][:1].copy()
    end = np.arange(1, n + 1)  # a leaf's subtree is itself
    order = np.argsort(pending.astype(np.int16), kind="stable")
    keyed = pending[order] * (n + 1) + order
    q = (pending[inner] - 1) * (n + 1)
    end[inner] = keyed[np.searchsorted(keyed, q + inner)] - q
    parent = np.zeros(n, np.int64)
    rank = np.zeros(n, np.int64)
    child, owner, left = inner + 1, inner, c[inner]
    r = 0
    while len(child):
        parent[child], rank[child] = owner, r
        r += 1
        more = left > r
        child, owner, left = end[child[more]], owner[more], left[more]
    # Child offsets packed as x << 32 | y << 16 | z: the shifts and sums never carry.
    offset = _PACKED_BIT[_NTH_BIT[mask[parent], rank]]
    compact = np.zeros(n, np.int64)
    compact[inner] = np.arange(len(inner))
    up = compact[parent[inner]]
    depth = np.ones(len(inner), np.int64)
    depth[0] = 0
    anc = up
    for _ in range(4):
        depth, anc = depth + depth[anc], anc[anc]
    base = offset[inner] << (16 - depth)
    base[0] = 0
    anc = up
    for _ in range(4):
        base, anc = base + base[anc], anc[anc]
    leaf = np.flatnonzero(c == 0)
    owner = compact[parent[leaf]]
    leaf_depth = depth[owner] + 1
    key = base[owner] + (offset[leaf] << (16 - leaf_depth))
    first = np.stack([key >> 32, (key >> 16) & 0xFFFF, key & 0xFFFF], axis=1) - _KEY_ORIGIN
    return first, np.left_shift(1, 16 - leaf_depth), rec["v"][leaf]


@dataclass(frozen=True, eq=False)
class Leaves:
    """The map's leaves: first voxel index, edge in voxels, occupied."""

    first: np.ndarray
    size: np.ndarray
    occupied: np.ndarray

    @classmethod
    def of(cls, data: bytes, occupancy_thres_log: float) -> Leaves:
        first, size, log_odds = stream_leaves(data)
        return cls(first, size, log_odds >= occupancy_thres_log)  # as isNodeOccupied

    def rasterise(self, k_lo: np.ndarray, k_hi: np.ndarray, only_occupied: bool) -> np.ndarray:
        """Voxels k_lo..k_hi (inclusive) that a leaf covers, as a grid."""
        shape = tuple(int(v) for v in k_hi - k_lo + 1)
        grid = np.zeros(shape, dtype=bool)
        f, n = self.first - k_lo, self.size
        keep = self.occupied.copy() if only_occupied else np.ones(len(n), dtype=bool)
        for axis in range(3):  # per column: 4x faster than on the (M, 3) array
            keep &= (f[:, axis] < shape[axis]) & (f[:, axis] + n > 0)
        f, n = f[keep], n[keep]
        whole = np.ones(len(n), dtype=bool)
        for axis in range(3):
            whole &= (f[:, axis] >= 0) & (f[:, axis] + n <= shape[axis])
        whole &= n < _SLICE_FROM
        flat = grid.reshape(-1)
        start = f @ np.array([shape[1] * shape[2], shape[2], 1])
        for size in np.unique(n[whole]):
            at = start[whole & (n == size)]
            flat[(at[:, None] + _cube_offsets(int(size), shape)[None]).reshape(-1)] = True
        dims = np.array(shape)
        for a, size in zip(f[~whole], n[~whole]):  # big, or across the edge: few
            lo, hi = np.maximum(a, 0), np.minimum(a + size, dims)
            grid[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
        return grid


def parse_leaves(export: MapExport) -> Leaves:
    """An export's leaves (first voxel index, edge in voxels, occupied), parsed once for
    whoever needs them besides the world (the mover tracker)."""
    return Leaves.of(export.data, 0.0)
