"""The grid search: its cells are surely valid, its paths pass narrow bands, and it says no."""

from __future__ import annotations

import math

import numpy as np
import shipped_settings
from planning_scenes import RES, add_box, free_tree, wall_with_gap, world_of

from avoidd.planning.base import Path
from avoidd.planning.collision import CollisionWorld
from avoidd.planning.grid_search import BLOCK_CELLS, grid_path
from avoidd.planning.ompl_planner import OmplPlanner
from avoidd.planning.smoothing import smooth

START = (0.0, 0.0, -1.5)
GOAL = (6.0, 0.0, -1.5)


def _length(points) -> float:
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def _crossing_east(points, x_m: float = 3.1) -> float | None:
    for a, b in zip(points, points[1:]):
        if (a[0] - x_m) * (b[0] - x_m) <= 0 and a[0] != b[0]:
            t = (x_m - a[0]) / (b[0] - a[0])
            return a[1] + t * (b[1] - a[1])
    return None


def _states_in(world: CollisionWorld, cells: np.ndarray, lo: np.ndarray, rng) -> np.ndarray:
    """Random states inside each of up to 3000 of the given cells."""
    index = np.argwhere(cells)
    pick = index[rng.choice(len(index), size=min(3000, len(index)), replace=False)]
    return (pick + lo + rng.uniform(0.0, 1.0, size=pick.shape)) * world.resolution_m


def test_surely_valid_cells_hold_only_valid_states():
    # Near rule included: the vehicle at the start sees a ball of 3.5 m; the goal side of
    # the wall is unknown beyond it.
    world = world_of(wall_with_gap(), START, GOAL)
    cells, lo = world.surely_valid_cells()
    rng = np.random.default_rng(0)
    states = _states_in(world, cells, lo, rng)
    assert len(states) == 3000
    assert world.valid(states).all()
    # ... and they are most of the valid space: the wall's neighbourhood is not lost.
    probe = rng.uniform(world.bounds.lo, world.bounds.hi, size=(20000, 3))
    valid = world.valid(probe)
    inside = cells[tuple((np.floor(probe[valid] / RES).astype(int) - lo).T)]
    assert inside.mean() > 0.9


def test_passes_the_gap_and_smooths_to_a_near_straight_path():
    world = world_of(wall_with_gap(), START, GOAL)
    raw = grid_path(world, START, GOAL)
    assert raw is not None and raw[0] == START and raw[-1] == GOAL
    path = smooth(raw, world.motion_valid)
    assert world.path_valid(path)
    y = _crossing_east(path)
    assert y is not None and 1.5 < y < 3.5
    # The shortest way through a gap at 1.5-3.5 m east, 3 m north of a start 6 m from the
    # goal: about 2 x hypot(3, 1.9). A coin-toss planner's paths are often far longer.
    assert _length(path) < 1.1 * 2 * math.hypot(3.0, 1.9)


def test_passes_a_gap_with_no_voxel_to_spare():
    world = world_of(wall_with_gap(gap=(1.5, 2.8)), START, GOAL)
    raw = grid_path(world, START, GOAL)
    assert raw is not None
    path = smooth(raw, world.motion_valid)
    assert world.path_valid(path)
    assert 1.5 < _crossing_east(path) < 2.8


def test_no_path_when_the_goal_is_walled_in():
    room = free_tree(radius_m=5.0)
    for lo, hi in (((2.0, -2.0, -4.0), (2.2, 2.0, 0.5)), ((5.8, -2.0, -4.0), (6.0, 2.0, 0.5)),
                   ((2.0, -2.0, -4.0), (6.0, -1.8, 0.5)), ((2.0, 1.8, -4.0), (6.0, 2.0, 0.5))):
        add_box(room, lo, hi)
    goal = (4.0, 0.0, -1.5)
    world = world_of(room, START, goal, near_m=0.0)
    assert world.valid_point(*goal)
    assert grid_path(world, START, goal) is None


def test_counts_its_work_on_the_meter():
    world = world_of(wall_with_gap(), START, GOAL)
    cells, edges = world.meter.cells, world.meter.edges
    grid_path(world, START, GOAL)
    assert world.meter.cells - cells >= world.surely_valid_cells()[0].size
    # Every block reached tries its 26 neighbours.
    assert world.meter.edges - edges >= 26 * (6.0 / (BLOCK_CELLS * RES))


def test_a_gap_only_single_cells_pass_is_found_on_cells():
    # 1.2 m: the box (yaw-free, 1.13 m) has one cell to spare, so no 2-cell block is valid.
    world = world_of(wall_with_gap(gap=(1.5, 2.7)), START, GOAL)
    assert grid_path(world, START, GOAL) is None
    assert grid_path(world, START, GOAL, block_cells=1, max_steps=1000) is None  # bounded
    raw = grid_path(world, START, GOAL, block_cells=1)
    assert raw is not None
    path = smooth(raw, world.motion_valid)
    assert world.path_valid(path)
    assert 1.5 < _crossing_east(path) < 2.7
    # The planner falls back to it before any sampling.
    planned = OmplPlanner(shipped_settings.planner()).plan(START, GOAL, world, 0.08)
    assert isinstance(planned, Path) and planned.source == "grid", planned
    assert world.path_valid(planned.points)
