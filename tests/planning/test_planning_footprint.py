"""The footprint that flies: the drone box facing along its motion, as its yaw does.

A window is passable when the box fits it facing through, a gap narrower than the box is
not, a valid state at a heading never collides with fcl's box at that yaw, and around a
turn a path is checked at every heading the yaw sweeps there."""

from __future__ import annotations

import math

import numpy as np
import octomap
import pytest
import shipped_settings
from fcl_map import FclBoxChecker, fcl_octree
from planning_scenes import (
    DENSE_VEHICLE,
    NEAR_M,
    RES,
    SETTINGS,
    add_box,
    bounds_around,
    carve,
    dense_field_rig,
)

from avoidd.planning.collision import ROUNDING_M, Bounds, CollisionWorld, headings_of
from avoidd.planning.grid_search import grid_path
from avoidd.planning.turn_room import give_turns_room

BOX_HALF = np.array(SETTINGS.box_size_m) / 2
WALL_X = 3.0
ALT = -1.5


def _window_tree(width_m: float, height_m: float | None = None) -> octomap.OcTree:
    """A 0.2 m wall across north at WALL_X, with one window of `width_m` (east) by
    `height_m` (down; None: floor to ceiling, a gap) centred on (0, ALT); space is seen on
    both sides."""
    tree = octomap.OcTree(RES)
    carve(tree, (0.0, 0.0, ALT))
    carve(tree, (6.0, 0.0, ALT))
    w = width_m / 2
    x0, x1 = WALL_X, WALL_X + 0.2
    add_box(tree, (x0, -11.0, -4.0), (x1, -w - RES / 2, 0.5))
    add_box(tree, (x0, w + RES / 2, -4.0), (x1, 11.0, 0.5))
    if height_m is not None:
        h = height_m / 2
        add_box(tree, (x0, -w, -4.0), (x1, w, ALT - h - RES / 2))
        add_box(tree, (x0, -w, ALT + h + RES / 2), (x1, w, 0.5))
    return tree


def _world(tree: octomap.OcTree, oriented: bool = True, rounding_m: float = 0.0
           ) -> CollisionWorld:
    """The box facing along its motion, or (not `oriented`) the disc it sweeps."""
    half = BOX_HALF if oriented else np.array(SETTINGS.half_extents_yawfree)
    extra = {"rounding_m": rounding_m} if oriented else {}
    return CollisionWorld.from_tree(
        tree, resolution_m=RES, bounds=Bounds((-2.0, -6.0, -3.5), (8.0, 6.0, -0.5)),
        half_extents=half, check_step_m=SETTINGS.check_step_m, oriented=oriented,
        round_xy=True, **extra)


def _through(world: CollisionWorld) -> bool:
    """Some straight motion north through the wall's plane is valid."""
    return any(world.motion_valid((WALL_X - 1.5, e, d), (WALL_X + 1.7, e, d))
               for e in np.arange(-0.5, 0.51, 0.05) for d in np.arange(ALT - 0.5, ALT + 0.51, 0.05))


@pytest.mark.parametrize("size_m", [1.2, 1.4])
def test_a_window_the_box_fits_facing_through_is_passable(size_m):
    tree = _window_tree(size_m, size_m)
    assert _through(_world(tree))
    # The disc the box sweeps at any yaw (its diagonal, 1.13 m) does not pass 1.2 m.
    if size_m == 1.2:
        assert not _through(_world(tree, oriented=False))


def test_a_gap_narrower_than_the_box_is_not():
    world = _world(_window_tree(0.9))
    assert not _through(world)
    # Nor sideways or at a slant.
    for heading in np.radians([20.0, 45.0, 70.0]):
        u = np.array([math.cos(heading), math.sin(heading), 0.0])
        mid = np.array([WALL_X + 0.1, 0.0, ALT])
        assert not world.motion_valid(mid - 2 * u, mid + 2 * u)


def test_a_window_mapped_a_voxel_narrower_at_each_edge_still_passes():
    """Depth noise along oblique rays puts a voxel of the frame into the window at each
    edge: 1.2 m in the world is 1.0 m in the map. The planner's rounding spends part of the
    box's margin there (ROUNDING_M); a 0.9 m gap mapped so (0.7-0.8 m) stays shut, and the
    box needs a map gap of at least 0.9 m (it fits that by 5 cm a side)."""
    assert not _through(_world(_window_tree(1.0, 1.0)))
    assert _through(_world(_window_tree(1.0, 1.0), rounding_m=ROUNDING_M))
    for mapped_m in (0.7, 0.8):
        assert not _through(_world(_window_tree(mapped_m), rounding_m=ROUNDING_M))


def test_the_window_is_passable_only_facing_through_it():
    """Flown sideways (heading 90 degrees off) the box's depth is across the window: it
    still fits; at 45 degrees its diagonal does not."""
    world = _world(_window_tree(1.2, 1.2))
    mid = np.array([WALL_X + 0.1, 0.0, ALT])
    slant = np.array([math.cos(math.radians(45.0)), math.sin(math.radians(45.0)), 0.0])
    assert not world.valid(mid[None], np.array([math.radians(45.0)]))[0]
    assert not world.motion_valid(mid - 1.5 * slant, mid + 1.5 * slant)
    assert world.valid(mid[None], np.array([0.0]))[0]


def test_a_turn_at_the_window_is_checked_at_every_heading_the_yaw_sweeps():
    world = _world(_window_tree(1.2, 1.2))
    before, after = (WALL_X - 1.5, 0.0, ALT), (WALL_X + 1.7, 0.0, ALT)
    assert world.path_valid([before, after])
    # The same line through the window, but turning 80 degrees right 0.7 m past the wall:
    # each segment is valid at its own heading, but the yaw turns while the vehicle is
    # still in the window.
    turn = (WALL_X + 0.9, 0.0, ALT)
    turned = [before, turn, (turn[0] + 0.5, 3.0, ALT)]
    assert world.motion_valid(turned[0], turned[1]) and world.motion_valid(turned[1], turned[2])
    assert not world.path_valid(turned)
    assert world.first_blocked_m(turned) is not None
    assert world.seen_free_m(turned) < math.dist(turned[0], turned[1])
    # Turning 3 m past the wall is fine.
    late = (WALL_X + 3.0, 0.0, ALT)
    assert world.path_valid([before, late, (late[0] + 0.5, 3.0, ALT)])


def test_the_grid_search_finds_the_window():
    tree = _window_tree(1.2, 1.2)
    world = _world(tree)
    # The window leaves the box two cells of room: the planner's search on single cells.
    path = grid_path(world, (0.0, -2.0, ALT), (6.0, 1.5, ALT), block_cells=1,
                     max_steps=12_000_000)
    assert path is not None
    # Its turns lie where the window starts: the yaw would sweep into its frame. Slid along
    # the straight run through it, they have room.
    assert not world.path_valid(path)
    roomy = give_turns_room(path, world)
    assert roomy is not None and world.path_valid(roomy)
    crossing = [(a, b) for a, b in zip(path, path[1:]) if a[0] < WALL_X + 0.1 <= b[0]]
    assert crossing
    assert grid_path(_world(tree, oriented=False), (0.0, -2.0, ALT), (6.0, 1.5, ALT),
                     block_cells=1, max_steps=12_000_000) is None


def test_the_planner_flies_through_the_window():
    from avoidd.planning.ompl_planner import OmplPlanner

    world = _world(_window_tree(1.2, 1.2))
    start, goal = (0.0, -2.0, ALT), (6.0, 1.5, ALT)
    planner = OmplPlanner(shipped_settings.planner(planner="rrt_connect"))
    path = planner.plan(start, goal, world, 0.5)
    assert hasattr(path, "points"), path
    assert world.path_valid(path.points)
    # Straight through the window and turning clear of it: a little over the corner route.
    assert path.length_m < 1.3 * (math.dist(start, (WALL_X + 0.1, 0.0, ALT))
                                  + math.dist((WALL_X + 0.1, 0.0, ALT), goal))


def test_headings_of_directions():
    h = headings_of(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, -1.0, 0.1]]))
    assert h[0] == 0.0 and h[1] == pytest.approx(math.pi / 2) and math.isnan(h[2])
    assert h[3] == pytest.approx(-3 * math.pi / 4)


@pytest.fixture(scope="module")
def dense():
    rig = dense_field_rig()
    m = rig.pipeline.map
    world = CollisionWorld.from_export(m.export(1.5), bounds=bounds_around(DENSE_VEHICLE),
                                       half_extents=BOX_HALF, near_center=DENSE_VEHICLE,
                                       near_radius_m=NEAR_M, oriented=True,
                                       check_step_m=SETTINGS.check_step_m)
    return m, world


@pytest.mark.parametrize("rounding_m", [0.0, ROUNDING_M])
def test_valid_at_a_heading_is_collision_free_for_fcl_at_that_yaw(dense, rounding_m):
    """With the rounding's allowance, the box less it is clear at every valid state."""
    m, world = dense
    if rounding_m:
        world = CollisionWorld.from_export(
            m.export(1.5), bounds=world.bounds, half_extents=BOX_HALF,
            near_center=DENSE_VEHICLE, near_radius_m=NEAR_M, oriented=True,
            check_step_m=SETTINGS.check_step_m, rounding_m=rounding_m)
    drone = FclBoxChecker(fcl_octree(m.snapshot(1.5)), BOX_HALF - [rounding_m, rounding_m, 0])
    rng = np.random.default_rng(11)
    points = rng.uniform(world.bounds.lo, world.bounds.hi, (20000, 3))
    headings = rng.uniform(-math.pi, math.pi, len(points))
    valid = world.valid(points, headings)
    assert valid.sum() > 500
    for p, h in zip(points[valid][:2500], headings[valid][:2500]):
        assert not drone.collides(p, h), (p, h)
    # With no heading: valid at some heading, and fcl agrees at that one.
    some = world.valid(points[:3000])
    assert some.sum() >= valid[:3000].sum()


def test_a_vertical_motion_is_checked_at_every_yaw(dense):
    m, world = dense
    drone = FclBoxChecker(fcl_octree(m.snapshot(1.5)), BOX_HALF)
    rng = np.random.default_rng(12)
    checked = 0
    for p in rng.uniform(world.bounds.lo + 1, world.bounds.hi - 1, (400, 3)):
        if world.motion_valid(p, p + (0.0, 0.0, -0.5)):
            checked += 1
            for yaw in np.linspace(0, math.pi, 9):
                assert not drone.collides(p, yaw)
    assert checked > 20


@pytest.mark.parametrize("width_m, facing", [(1.2, True), (2.4, False)])
def test_the_box_faces_its_way_only_where_the_disc_finds_no_way(width_m, facing):
    """With `oriented`, a path is planned for the disc the box sweeps at any yaw where one
    exists (its diagonal stays clear whatever the yaw does); the box facing its way, with
    only its margin beside the airframe, flies the 1.2 m window the disc cannot pass."""
    from avoidd.planning.base import Path
    from avoidd.planning.ompl_planner import OmplPlanner

    world = _world(_window_tree(width_m, width_m))
    path = OmplPlanner(SETTINGS).plan((0.0, 0.0, ALT), (6.0, 0.0, ALT), world, 1.0)
    assert isinstance(path, Path), path
    assert path.yaw_free is not facing
    assert world.for_path(path).path_valid(path.points)
    assert world.path_valid(path.points)
    assert world.yaw_free().path_valid(path.points) is not facing
