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

from avoidd.geometry import NED
from avoidd.planning.collision import EVERY, SOME_HEADINGS, CollisionWorld

# Edge of a search block, in grid cells: 2 (0.2 m at 0.1 m voxels) keeps the search a tenth
# of the cost of the fine grid and still passes bands 0.4 m wide.
BLOCK_CELLS = 2
_STEPS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                   if (i, j, k) != (0, 0, 0)])


def _heading_index(step: np.ndarray) -> int:
    """Which grid of `surely_valid_blocks` a step checks: the heading it faces (mod pi:
    a step and its reverse share one), or every heading for a vertical step."""
    if step[0] == 0 and step[1] == 0:
        return EVERY
    h = math.atan2(step[1], step[0]) % math.pi
    return int(np.argmin(np.abs(((SOME_HEADINGS - h) + math.pi / 2) % math.pi - math.pi / 2)))


_STEP_HEADING = np.array([_heading_index(step) for step in _STEPS])
# A block the map has not seen costs this many seen ones: a way through seen-free space
# beats a shorter one through the unseen, which is where paths turn out blocked.
UNSEEN_COST = 3


def grid_path(world: CollisionWorld, start: NED, goal: NED, block_cells: int = BLOCK_CELLS,
              max_steps: int | None = None) -> list[NED] | None:
    """Start, block centres, goal: a path of neighbouring blocks whose every cell is valid,
    or None when no such path joins blocks in straight sight of start and goal, or when
    the waves took more than `max_steps` steps between blocks. Unchecked between the
    blocks' centres: the caller re-checks (see the module docstring)."""
    f = block_cells
    by_heading, lo = world.surely_valid_blocks(f)
    n = np.array(by_heading.shape[1:])
    # Per heading, a frame of False: no step leaves the grid.
    stack = np.zeros((len(by_heading), *(n + 2)), dtype=bool)
    stack[:, 1:-1, 1:-1, 1:-1] = by_heading
    # A block the search may stand in: valid at some heading it may step with.
    blocks = stack.any(axis=0)
    res = world.resolution_m

    def centre(index: np.ndarray) -> np.ndarray:
        return ((index - 1) * f + lo + f / 2) * res

    ends = [_end_block(world, blocks, p, centre, lo, f) for p in (start, goal)]
    if ends[0] is None or ends[1] is None:
        return None
    strides = np.array([blocks.shape[1] * blocks.shape[2], blocks.shape[2], 1])
    steps = _STEPS @ strides
    flat = stack.reshape(len(stack), -1)
    s_i, g_i = int(ends[0] @ strides), int(ends[1] @ strides)
    unseen = world.unseen_blocks(f)
    if unseen is not None and unseen.any():
        cost = np.full(blocks.shape, UNSEEN_COST, dtype=np.int32)
        cost[1:-1, 1:-1, 1:-1][~unseen] = 1
        chain = _cheapest(flat, cost.reshape(-1), steps, s_i, g_i, world, max_steps)
        if chain is None:
            return None
        return _points(start, goal, chain, blocks.shape, centre)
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
            ok = (level[nxt] == level[here] - 1) & flat[_STEP_HEADING, nxt] \
                & flat[_STEP_HEADING, here]
            nxt = nxt[ok]
            at = centre(np.stack(np.unravel_index(nxt, blocks.shape), axis=1))
            here = int(nxt[int(np.argmin(np.sum((at - target) ** 2, axis=1)))])
            out.append(here)
        return out

    chain = way_down(from_start, centre(ends[0]))[::-1] + [middle] + \
        way_down(from_goal, centre(ends[1]))
    return _points(start, goal, chain, blocks.shape, centre)


def _points(start: NED, goal: NED, chain: list[int], shape: tuple[int, ...],
            centre) -> list[NED]:
    """Start, the chain of blocks as points, goal. A run of steps in one direction is one
    straight segment: only its ends are kept, so the smoothing that follows checks a few
    long chords, not one per block."""
    index = np.stack(np.unravel_index(np.array(chain), shape), axis=1)
    turn = np.any(np.diff(index[1:], axis=0) != np.diff(index[:-1], axis=0), axis=1)
    keep = np.concatenate([[True], turn, [True]]) if len(index) > 1 else np.array([True])
    points = [(float(x), float(y), float(z)) for x, y, z in centre(index[keep])]
    return [start, *points, goal]


def _cheapest(flat: np.ndarray, cost: np.ndarray, steps: np.ndarray, a: int, b: int,
              world: CollisionWorld, max_steps: int | None = None) -> list[int] | None:
    """The cheapest chain of blocks from `a` to `b` (entering a block costs `cost`, see
    UNSEEN_COST; steps as for `_meet`), by buckets of equal cost (Dial's algorithm: costs
    are small integers); None when `b` is cut off or `max_steps` are spent."""
    size = flat.shape[1]
    never = np.iinfo(np.int32).max
    dist = np.full(size, never, dtype=np.int32)
    parent = np.full(size, -1, dtype=np.int64)
    dist[a] = 0
    buckets: dict[int, list[np.ndarray]] = {0: [np.array([a])]}
    heading = _STEP_HEADING[None, :]
    spent = 0
    while buckets and (max_steps is None or spent < max_steps):
        level = min(buckets)
        front = np.unique(np.concatenate(buckets.pop(level)))
        front = front[dist[front] == level]
        if not front.size:
            continue
        if np.any(front == b):
            chain = [b]
            while chain[-1] != a:
                chain.append(int(parent[chain[-1]]))
            return chain[::-1]
        here = front[:, None]
        nxt = here + steps[None, :]
        world.meter.edges += nxt.size
        spent += nxt.size
        ok = flat[heading, nxt] & flat[heading, here]
        src, nxt = np.broadcast_to(here, nxt.shape)[ok], nxt[ok]
        tentative = level + cost[nxt]
        better = tentative < dist[nxt]
        src, nxt, tentative = src[better], nxt[better], tentative[better]
        # Several fronts reach one block: the cheapest (then any) wins.
        order = np.lexsort((tentative, nxt))
        src, nxt, tentative = src[order], nxt[order], tentative[order]
        first = np.concatenate([[True], nxt[1:] != nxt[:-1]]) if nxt.size else nxt.astype(bool)
        src, nxt, tentative = src[first], nxt[first], tentative[first]
        dist[nxt], parent[nxt] = tentative, src
        for t in np.unique(tentative):
            buckets.setdefault(int(t), []).append(nxt[tentative == t])
    return None


def _meet(flat: np.ndarray, steps: np.ndarray, a: int, b: int, world: CollisionWorld,
          max_steps: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Waves from both ends, the smaller front grown first, until they meet: the steps
    from `a` and from `b` to each block reached, and the blocks where they met; None when a
    wave dies out first (the ends are not joined) or `max_steps` are spent. A step joins
    two blocks valid at its heading (`flat` holds one row per heading, see
    _STEP_HEADING). Two waves of half the length reach about half the blocks one wave would
    in the planning box's flat slab."""
    size = flat.shape[1]
    levels = [np.full(size, -1, dtype=np.int32) for _ in range(2)]
    levels[0][a] = levels[1][b] = 0
    if a == b:
        return levels[0], levels[1], np.array([a])
    fronts = [np.array([a]), np.array([b])]
    waves = [0, 0]
    stamp = np.zeros(size, dtype=np.int64)
    spent = 0
    while max_steps is None or spent < max_steps:
        k = 0 if len(fronts[0]) <= len(fronts[1]) else 1
        mine, other = levels[k], levels[1 - k]
        front = fronts[k][:, None]
        nxt = front + steps[None, :]
        world.meter.edges += nxt.size
        spent += nxt.size
        ok = flat[_STEP_HEADING[None, :], nxt] & flat[_STEP_HEADING[None, :], front]
        nxt = nxt[ok]
        nxt = nxt[mine[nxt] < 0]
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
