"""A breadth-first search on blocks of surely-valid cells: the path sampling planners miss.

In a narrow band (a corridor's bend, a gap the box fits through with a voxel to spare) a
sampling planner must draw states inside the band by chance, and within its budget it often
does not. Waves over the blocks of the collision world's grid, one from each end until they
meet, find a way through any band two cells wide in one bounded pass, its cost set by the
grid, not by luck. They walk 26-connected blocks, so the raw path zigzags: runs in one
direction become single segments, and the planner shortcuts and smooths the path like any
other, and re-checks it against the world, so a search on blocks only ever adds a path
that the true checks accept.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.planning.base import NED
from avoidd.planning.collision import CollisionWorld

# Edge of a search block, in grid cells: 2 (0.2 m at 0.1 m voxels) keeps the search a tenth
# of the cost of the fine grid and still passes bands 0.4 m wide.
BLOCK_CELLS = 2
_STEPS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                   if (i, j, k) != (0, 0, 0)])


def grid_path(world: CollisionWorld, start: NED, goal: NED, block_cells: int = BLOCK_CELLS,
              max_steps: int | None = None) -> list[NED] | None:
    """Start, block centres, goal: a path of neighbouring blocks whose every cell is valid,
    or None when no such path joins blocks in straight sight of start and goal, or when
    the waves took more than `max_steps` steps between blocks. Unchecked between the
    blocks' centres: the caller re-checks (see the module docstring)."""
    f = block_cells
    cells, lo = world.surely_valid_cells()
    n = np.array(cells.shape) // f
    blocks = np.zeros(tuple(n + 2), dtype=bool)  # a frame of False: no step leaves the grid
    inner = np.ones(tuple(n), dtype=bool)
    for di in range(f):
        for dj in range(f):
            for dk in range(f):
                inner &= cells[di:n[0] * f:f, dj:n[1] * f:f, dk:n[2] * f:f]
    blocks[1:-1, 1:-1, 1:-1] = inner
    world.meter.cells += cells.size
    res = world.resolution_m

    def centre(index: np.ndarray) -> np.ndarray:
        return ((index - 1) * f + lo + f / 2) * res

    ends = [_end_block(world, blocks, p, centre, lo, f) for p in (start, goal)]
    if ends[0] is None or ends[1] is None:
        return None
    strides = np.array([blocks.shape[1] * blocks.shape[2], blocks.shape[2], 1])
    steps = _STEPS @ strides
    flat = blocks.reshape(-1)
    s_i, g_i = int(ends[0] @ strides), int(ends[1] @ strides)
    met = _meet(flat, steps, s_i, g_i, world, max_steps)
    if met is None:
        return None
    from_start, from_goal, where = met
    # Waves count steps, and many blocks tie where they meet: the one on the straightest
    # way from end to end is the middle.
    at = centre(np.stack(np.unravel_index(where, blocks.shape), axis=1))
    detour = (np.linalg.norm(at - centre(ends[0]), axis=1)
              + np.linalg.norm(at - centre(ends[1]), axis=1))
    middle = int(where[int(np.argmin(detour))])

    def way_down(level: np.ndarray, target: np.ndarray) -> list[int]:
        """Blocks from `middle` down its wave to the wave's source, the straightest way."""
        here, out = middle, []
        while level[here] > 0:
            nxt = here + steps
            nxt = nxt[level[nxt] == level[here] - 1]
            at = centre(np.stack(np.unravel_index(nxt, blocks.shape), axis=1))
            here = int(nxt[int(np.argmin(np.sum((at - target) ** 2, axis=1)))])
            out.append(here)
        return out

    chain = way_down(from_start, centre(ends[0]))[::-1] + [middle] + \
        way_down(from_goal, centre(ends[1]))
    index = np.stack(np.unravel_index(np.array(chain), blocks.shape), axis=1)
    # A run of steps in one direction is one straight segment: only its ends are kept, so
    # the smoothing that follows checks a few long chords, not one per block.
    turn = np.any(np.diff(index[1:], axis=0) != np.diff(index[:-1], axis=0), axis=1)
    keep = np.concatenate([[True], turn, [True]]) if len(index) > 1 else np.array([True])
    points = [(float(x), float(y), float(z)) for x, y, z in centre(index[keep])]
    return [start, *points, goal]


def _meet(flat: np.ndarray, steps: np.ndarray, a: int, b: int, world: CollisionWorld,
          max_steps: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Waves from both ends, the smaller front grown first, until they meet: the steps
    from `a` and from `b` to each block reached, and the blocks where they met; None when a
    wave dies out first (the ends are not joined) or `max_steps` are spent. Two waves of
    half the length reach about half the blocks one wave would in the planning box's flat
    slab."""
    levels = [np.full(flat.size, -1, dtype=np.int32) for _ in range(2)]
    levels[0][a] = levels[1][b] = 0
    if a == b:
        return levels[0], levels[1], np.array([a])
    fronts = [np.array([a]), np.array([b])]
    waves = [0, 0]
    stamp = np.zeros(flat.size, dtype=np.int64)
    spent = 0
    while max_steps is None or spent < max_steps:
        k = 0 if len(fronts[0]) <= len(fronts[1]) else 1
        mine, other = levels[k], levels[1 - k]
        nxt = (fronts[k][:, None] + steps[None, :]).reshape(-1)
        world.meter.edges += nxt.size
        spent += nxt.size
        nxt = nxt[flat[nxt] & (mine[nxt] < 0)]
        if not nxt.size:
            return None
        order = np.arange(nxt.size)
        stamp[nxt] = order  # duplicates: only the last write of each block survives
        nxt = nxt[stamp[nxt] == order]
        waves[k] += 1
        mine[nxt] = waves[k]
        fronts[k] = nxt
        met = nxt[other[nxt] >= 0]
        if met.size:
            return levels[0], levels[1], met
    return None


def _end_block(world: CollisionWorld, blocks: np.ndarray, point: NED, centre, lo: np.ndarray,
               f: int) -> np.ndarray | None:
    """The valid block nearest `point`, among its own and its neighbours, whose centre it
    sees in a straight line (a start or goal in a band's edge lies in a partial block)."""
    here = (np.floor(np.asarray(point, float) / world.resolution_m).astype(np.int64) - lo) // f + 1
    best, best_d = None, math.inf
    for step in np.vstack([np.zeros((1, 3), np.int64), _STEPS]):
        index = here + step
        if np.any(index < 1) or np.any(index >= np.array(blocks.shape) - 1):
            continue
        if not blocks[tuple(index)]:
            continue
        c = centre(index)
        d = math.dist(point, c)
        if d < best_d and world.motion_valid(point, c):
            best, best_d = index, d
    return best
