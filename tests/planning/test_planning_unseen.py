"""Never climb or descend into space not seen: above and below a leg's altitude band only
space seen free is valid, wherever it is, as near the vehicle."""

from __future__ import annotations

import numpy as np
import octomap
import shipped_settings
from planning_scenes import RES, SETTINGS, add_box, carve

from avoidd.planning.base import Path
from avoidd.planning.collision import Bounds, CollisionWorld
from avoidd.planning.grid_search import UNSEEN_COST
from avoidd.planning.ompl_planner import OmplPlanner

START, GOAL = (0.0, 0.0, -1.5), (8.0, 0.0, -1.5)
BAND = (-2.0, -1.0)


def _fan(tree: octomap.OcTree, center, max_elevation_deg: float, radius_m: float = 7.0,
         step_deg: float = 0.5) -> None:
    """Seen-free space within `max_elevation_deg` of the horizon around `center`, as a camera
    that pans all round sees it: nothing straight above or below. Rays every `step_deg`
    leave no voxel within the radius unseen."""
    az, el = np.meshgrid(np.radians(np.arange(-180.0, 180.0, step_deg)),
                         np.radians(np.arange(-max_elevation_deg, max_elevation_deg + 1e-9,
                                              step_deg)))
    azimuth, elevation = az.reshape(-1), el.reshape(-1)
    d = np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                  -np.sin(elevation)], axis=1)
    origin = np.asarray(center, float)
    tree.insertPointCloud(origin + 2 * radius_m * d, origin, maxrange=radius_m,
                          lazy_eval=False, discretize=False)


def _world(tree: octomap.OcTree, band=BAND) -> CollisionWorld:
    return CollisionWorld.from_tree(
        tree, resolution_m=RES, bounds=Bounds((-6.0, -10.0, -5.0), (14.0, 10.0, 0.5)),
        half_extents=np.array(SETTINGS.box_size_m) / 2, near_center=START, near_radius_m=1.0,
        check_step_m=SETTINGS.check_step_m, oriented=True, round_xy=True,
        **({"band_down_m": band} if band is not None else {}))


def _wall_with_a_high_gap() -> octomap.OcTree:
    """A wall across the way 3 m north, from the floor to 3 m and from 4 m up: its only gap
    is above the leg's band, where a camera that sees 20 degrees above the horizon has not
    looked. (The rays stop short of the wall: octomap's rays would carve through it, and
    what lies behind a wall is what a camera does not see.)"""
    tree = octomap.OcTree(RES)
    _fan(tree, START, 20.0, radius_m=2.9)
    add_box(tree, (3.0, -11.0, -3.0), (3.2, 11.0, 0.0))
    add_box(tree, (3.0, -11.0, -7.0), (3.2, 11.0, -4.0))
    return tree


def test_a_path_may_come_down_where_the_camera_saw_over_the_top():
    """Unseen space above the band is allowed below the highest seen-free voxel of its
    column: a vehicle that flew over an obstacle may come down behind it where the camera
    saw over the top (its columns seen free higher up), never above what it saw."""
    tree = octomap.OcTree(RES)
    _fan(tree, START, 20.0)  # 5 m out: seen free up to 3.3 m up
    _fan(tree, (5.0, 0.0, -4.0), 5.0, radius_m=3.0)  # a look out level at 4 m
    world = _world(tree)
    between = np.array([[5.0, 0.0, -3.6]])  # unseen, below the column's seen top
    assert not world._near.at(world._cells(between), outside=False)[0]
    assert world.valid(between)[0]
    assert not world.valid(np.array([[5.0, 0.0, -4.6]]))[0]  # above it
    assert not world.valid(np.array([[11.0, 0.0, -3.6]]))[0]  # a column never seen


def test_unseen_space_above_the_band_is_invalid_far_from_the_vehicle_too():
    tree = octomap.OcTree(RES)
    _fan(tree, START, 20.0)
    world, free_for_all = _world(tree), _world(tree, band=None)
    ahead_level = np.array([[3.0, 0.0, -1.5], [6.0, 2.0, -1.5]])
    overhead = np.array([[3.5, 0.0, -3.5], [2.0, 1.0, -0.3]])  # 2 m up, and near the floor
    assert world.valid(ahead_level).all()
    assert not world.valid(overhead).any()
    assert free_for_all.valid(overhead).all()  # the old rule: unknown far away is free
    # Seen, the same space is valid.
    tree2 = octomap.OcTree(RES)
    _fan(tree2, START, 45.0)
    assert _world(tree2).valid(overhead).all()


def test_no_climb_through_an_unseen_gap_until_it_is_seen():
    tree = _wall_with_a_high_gap()
    planner = OmplPlanner(shipped_settings.planner(planner="rrt_connect"))
    blind = planner.plan(START, GOAL, _world(tree), 1.0)
    assert not isinstance(blind, Path), blind  # over the wall only through the unseen
    old = planner.plan(START, GOAL, _world(tree, band=None), 1.0)
    assert isinstance(old, Path) and min(p[2] for p in old.points) < -3.0
    _fan(tree, (1.5, 0.0, -1.5), 60.0)  # the camera looks up at the gap
    _fan(tree, (5.0, 0.0, -3.5), 60.0)  # ... and beyond it
    seen = planner.plan(START, GOAL, _world(tree), 1.0)
    assert isinstance(seen, Path), seen
    assert _world(tree).path_valid(seen.points)


def _two_gaps() -> octomap.OcTree:
    """A wall across north at 3 m with two gaps: one at 2.5 m west, where the map has seen
    everything around, and one at 3.2 m east, nearer the straight line to the goal, where it
    has not."""
    tree = octomap.OcTree(RES)
    carve(tree, (0.0, -2.5, -1.5))
    carve(tree, (6.0, -2.5, -1.5))
    for y0, y1 in ((-11.0, -3.3), (-1.7, 2.4), (4.0, 11.0)):
        add_box(tree, (3.0, y0 + RES / 2, -5.0), (3.2, y1 - RES / 2, 0.5))
    return tree


def _crossing_east_m(points) -> float:
    for a, b in zip(points, points[1:]):
        if a[0] < 3.1 <= b[0]:
            t = (3.1 - a[0]) / (b[0] - a[0])
            return a[1] + t * (b[1] - a[1])
    raise AssertionError(f"never crosses the wall: {points}")


def test_a_seen_opening_beats_a_shorter_way_through_the_unseen():
    tree = _two_gaps()
    start, goal = (0.0, 0.0, -1.5), (6.0, 1.5, -1.5)
    planner = OmplPlanner(shipped_settings.planner(planner="rrt_connect"))
    priced = planner.plan(start, goal, _world(tree), 1.0)
    assert isinstance(priced, Path), priced
    assert _crossing_east_m(priced.points) < -1.7  # the seen gap
    # Through the unseen east gap is valid and shorter, but dearer with the unseen priced.
    east = [start, (1.0, 3.2, -1.5), (4.6, 3.2, -1.5), goal]
    world = _world(tree)
    assert world.path_valid(east)
    assert Path(tuple(east)).length_m < priced.length_m
    assert world.priced_m(np.array(east), UNSEEN_COST) > \
        world.priced_m(np.array(priced.points), UNSEEN_COST)


def test_the_scalar_check_agrees_with_the_vector_one_off_the_band():
    tree = octomap.OcTree(RES)
    _fan(tree, START, 20.0)
    _fan(tree, (5.0, 0.0, -4.0), 5.0, radius_m=3.0)
    world = _world(tree)
    points = np.random.default_rng(0).uniform(world.bounds.lo, world.bounds.hi, (5000, 3))
    vector = world.valid(points)
    assert 500 < vector.sum() < len(points)
    assert np.array_equal(vector, [world.valid_point(*p) for p in points])
