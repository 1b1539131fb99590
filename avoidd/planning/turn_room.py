"""Room to turn: move a path's turns out of the tight places it passes facing one way.

The vehicle faces along its path, so a window it fits only facing through must not be where
it turns: around a vertex its yaw sweeps from one segment's heading to the next's, over
about a metre either side (CollisionWorld.path_valid checks that sweep). A search on a grid
or a sampling planner turns wherever its segments happen to meet, often right at the edge
of such a window. Each vertex whose sweep touches something slides along one of its two
segments, away from the tight place, so the straight run through it grows until the turn
has room: later along the incoming segment, or earlier along the outgoing one. Every
candidate is re-checked; what cannot be given room is reported, not flown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from avoidd.geometry import NED
from avoidd.planning.collision import CollisionWorld

_SLIDE_STEP_M = 0.25
_MAX_SLIDE_M = 2.5
_SAME_M = 1e-6


def _ned(p: np.ndarray) -> NED:
    return (float(p[0]), float(p[1]), float(p[2]))


def _local(points: list[NED], i: int) -> list[NED]:
    """The segments and turns a change of vertex i alters, up to its own turn: the turn
    after it is the next to be given room, once this one has it."""
    return points[max(0, i - 2):i + 2]


def give_turns_room(points: Sequence[NED], world: CollisionWorld) -> list[NED] | None:
    """`points` with each vertex whose yaw sweep fails slid until it passes (see the module
    docstring), or None when some vertex cannot be; the path as it is when it is valid."""
    pts = [tuple(map(float, p)) for p in points]
    if world.path_valid(pts):
        return pts
    for _ in range(2 * len(pts)):
        bad = next((i for i in range(1, len(pts) - 1)
                    if not world.path_valid(pts[max(0, i - 1):i + 2])), None)
        if bad is None:
            return pts if world.path_valid(pts) else None
        moved = _slide(pts, bad, world)
        if moved is None:
            return None
        pts = moved
    return pts if world.path_valid(pts) else None


def _slide(pts: list[NED], i: int, world: CollisionWorld) -> list[NED] | None:
    """Vertex i moved along its incoming segment (past its end) or back along its outgoing
    one, the least distance that makes the vertices around it valid."""
    a, v, b = (np.asarray(pts[k], float) for k in (i - 1, i, i + 1))
    u_in, u_out = v - a, b - v
    n_in, n_out = np.linalg.norm(u_in), np.linalg.norm(u_out)
    if n_in < _SAME_M or n_out < _SAME_M:
        return pts[:i] + pts[i + 1:]
    u_in, u_out = u_in / n_in, u_out / n_out
    for k in range(1, math.floor(_MAX_SLIDE_M / _SLIDE_STEP_M) + 1):
        d = k * _SLIDE_STEP_M
        for moved in (v + d * u_in, v - d * u_out):
            candidate = pts[:i] + [_ned(moved)] + pts[i + 1:]
            # A vertex slid past its neighbour along the segment is that neighbour's turn.
            candidate = [p for j, p in enumerate(candidate)
                         if j == 0 or math.dist(p, candidate[j - 1]) > _SAME_M]
            if world.path_valid(_local(candidate, i)):
                return candidate
    return None
