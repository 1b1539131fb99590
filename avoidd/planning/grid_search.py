"""A breadth-first search on blocks of surely-valid cells: the path sampling planners miss.

In a narrow band (a corridor's bend, a gap the box fits through with a voxel to spare) a
sampling planner must draw states inside the band by chance, and within its budget it often
does not. A wave from the goal over every block of the collision world's grid finds a way
through any band two cells wide in one bounded pass, its cost set by the grid, not by luck.
It walks 26-connected blocks, so its raw path zigzags: the planner shortcuts and smooths it
like any other, and re-checks it against the world, so a search on blocks only ever adds a
path that the true checks accept.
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


def grid_path(world: CollisionWorld, start: NED, goal: NED,
              block_cells: int = BLOCK_CELLS) -> list[NED] | None:
    """Start, block centres, goal: a path of neighbouring blocks whose every cell is valid,
    or None when no such path joins blocks in straight sight of start and goal. Unchecked
    between the blocks' centres: the caller re-checks (see the module docstring)."""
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
    level = _levels(flat, steps, g_i, s_i, world)
    if level is None:
        return None
    path = [start]
    here, target = s_i, centre(ends[1])
    while here != g_i:
        nxt = here + steps
        nxt = nxt[level[nxt] == level[here] - 1]
        at = centre(np.stack(np.unravel_index(nxt, blocks.shape), axis=1))
        k = int(np.argmin(np.sum((at - target) ** 2, axis=1)))  # the straightest way down
        here = int(nxt[k])
        path.append((float(at[k][0]), float(at[k][1]), float(at[k][2])))
    path.append(goal)
    return path


def _levels(flat: np.ndarray, steps: np.ndarray, source: int, until: int,
            world: CollisionWorld) -> np.ndarray | None:
    """Steps from `source` to each block reached, wave by wave until `until` is; None when
    the wave dies out first."""
    level = np.full(flat.size, -1, dtype=np.int32)
    stamp = np.zeros(flat.size, dtype=np.int64)
    level[source] = 0
    front = np.array([source])
    wave = 0
    while level[until] < 0:
        nxt = (front[:, None] + steps[None, :]).reshape(-1)
        world.meter.edges += nxt.size
        nxt = nxt[flat[nxt] & (level[nxt] < 0)]
        if not nxt.size:
            return None
        order = np.arange(nxt.size)
        stamp[nxt] = order  # duplicates: only the last write of each block survives
        nxt = nxt[stamp[nxt] == order]
        wave += 1
        level[nxt] = wave
        front = nxt
    return level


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
