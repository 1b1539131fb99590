"""The OMPL planner on hand-built scenes and the simulated camera's dense field."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shipped_settings
from fcl_map import FclBoxChecker, fcl_octree
from planning_scenes import (
    DENSE_VEHICLE,
    HALF,
    NEAR_M,
    RES,
    SETTINGS,
    add_box,
    dense_field_rig,
    free_tree,
    snapshot_of,
    wall_with_gap,
    world_of,
)

from avoidd.planning.base import FailureKind, Path, PlanningFailure
from avoidd.planning.collision import CollisionWorld
from avoidd.planning.compute import ModelMeter
from avoidd.planning.ompl_planner import OmplPlanner
from avoidd.planning.registry import make_planner
from avoidd.planning.settings import OMPL_PLANNERS
from avoidd.planning.state_box import state_box

START = (0.0, 0.0, -1.5)
GOAL = (6.0, 0.0, -1.5)
BUDGET_S = 0.5
KINDS = set(FailureKind)


@pytest.fixture(scope="module")
def wall():
    tree = wall_with_gap()
    return tree, world_of(tree, START, GOAL)


def _fcl_free(tree, points) -> bool:
    """Every 5 cm along the path, the yaw-free box is clear for fcl."""
    checker = FclBoxChecker(fcl_octree(snapshot_of(tree)), HALF)
    for a, b in zip(points, points[1:]):
        n = max(1, math.ceil(math.dist(a, b) / 0.05))
        for t in np.arange(n + 1) / n:
            if checker.collides(np.add(a, t * np.subtract(b, a))):
                return False
    return True


def _through_gap(points, x_m: float = 3.1) -> bool:
    """Where the path crosses the wall's plane, it is inside the gap (east 1.5-3.5 m)."""
    for a, b in zip(points, points[1:]):
        if (a[0] - x_m) * (b[0] - x_m) <= 0 and a[0] != b[0]:
            t = (x_m - a[0]) / (b[0] - a[0])
            y = a[1] + t * (b[1] - a[1])
            return 1.5 < y < 3.5
    return False


def test_empty_space_gives_the_straight_line():
    world = world_of(free_tree(radius_m=5.0), START, (4.0, 1.0, -1.0))
    path = OmplPlanner(SETTINGS).plan(START, (4.0, 1.0, -1.0), world, BUDGET_S)
    assert isinstance(path, Path)
    assert path.source == "straight" and path.points == (START, (4.0, 1.0, -1.0))
    no_map = OmplPlanner(SETTINGS).plan(START, GOAL, None, BUDGET_S)
    assert no_map.kind == FailureKind.NO_PATH_FOUND


def test_a_wall_with_a_gap_is_passed_through_the_gap(wall):
    tree, world = wall
    path = OmplPlanner(SETTINGS).plan(START, GOAL, world, BUDGET_S)
    assert isinstance(path, Path), path
    assert path.source in ("grid", "rrt_connect", "informed_rrt_star")
    assert path.points[0] == START and path.goal == GOAL
    assert all(world.motion_valid(a, b) for a, b in zip(path.points, path.points[1:]))
    assert _through_gap(path.points)
    assert _fcl_free(tree, path.points)
    print(f"\nwall with a gap: {path.compute_ms:.1f} ms, {path.length_m:.2f} m, "
          f"{len(path.points)} points")


@pytest.mark.parametrize("name", OMPL_PLANNERS)
def test_every_planner_passes_the_gap(wall, name):
    tree, world = wall
    for staged in (True, False):
        planner = make_planner(name, shipped_settings.planner(staged=staged))
        assert planner.name == name
        path = planner.plan(START, GOAL, world, BUDGET_S)
        assert isinstance(path, Path), (name, staged, path)
        assert world.path_valid(path.points) and _through_gap(path.points)
        if not staged:
            assert path.source == name
    assert _fcl_free(tree, path.points)


def test_thesis_mode_returns_the_raw_planner_path(wall):
    """No straight shortcut even in the open, no smoothing: the planner's own states."""
    open_world = world_of(free_tree(radius_m=5.0), START, (4.0, 0.0, -1.5))
    thesis = OmplPlanner(shipped_settings.planner(planner="rrt_connect", staged=False))
    path = thesis.plan(START, (4.0, 0.0, -1.5), open_world, 0.2)
    assert path.source == "rrt_connect"
    _, world = wall
    raw = OmplPlanner(shipped_settings.planner(planner="rrt_connect", staged=False)).plan(
        START, GOAL, world, BUDGET_S)
    assert isinstance(raw, Path) and raw.source == "rrt_connect"
    assert world.path_valid(raw.points)
    # RRTConnect's raw states sit at most range_m apart, and there is no corner cutting.
    steps = [math.dist(a, b) for a, b in zip(raw.points, raw.points[1:])]
    assert max(steps) <= SETTINGS.range_m + 1e-6


def test_goal_inside_an_obstacle_is_repaired_next_to_it():
    tree = free_tree(radius_m=5.5)
    add_box(tree, (4.7, -0.3, -4.0), (5.3, 0.3, 0.5))
    goal = (5.0, 0.0, -1.5)
    world = world_of(tree, START, goal)
    assert not world.valid_point(*goal)
    path = OmplPlanner(SETTINGS).plan(START, goal, world, BUDGET_S)
    assert isinstance(path, Path), path
    assert path.points[0] == START
    assert 0.5 < math.dist(path.goal, goal) <= SETTINGS.repair_radius_m
    assert world.valid_point(*path.goal) and world.path_valid(path.points)


def test_start_in_an_inflated_zone_is_repaired_first():
    tree = free_tree(radius_m=5.0)
    add_box(tree, (0.4, -1.0, -2.5), (0.6, 1.0, -0.5))  # a board 0.4 m ahead of the start
    goal = (-4.0, 0.0, -1.5)
    world = world_of(tree, START, goal)
    assert not world.valid_point(*START)
    path = OmplPlanner(SETTINGS).plan(START, goal, world, BUDGET_S)
    assert isinstance(path, Path), path
    assert path.points[0] == START and path.goal == goal
    assert math.dist(path.points[0], path.points[1]) <= SETTINGS.repair_radius_m
    assert world.path_valid(path.points[1:])


def test_start_with_no_valid_state_nearby_fails_by_name():
    tree = free_tree(radius_m=5.0)
    add_box(tree, (-1.2, -1.2, -4.0), (1.2, 1.2, 0.5))  # the vehicle is inside a solid
    world = world_of(tree, START, GOAL)
    result = OmplPlanner(SETTINGS).plan(START, GOAL, world, BUDGET_S)
    assert result == PlanningFailure(FailureKind.START_OCCUPIED, result.detail)


def test_an_enclosed_goal_fails_by_name_at_once():
    tree = free_tree(radius_m=5.5)
    for lo, hi in (((2.0, -2.0, -4.0), (2.2, 2.0, 0.5)), ((5.8, -2.0, -4.0), (6.0, 2.0, 0.5)),
                   ((2.0, -2.0, -4.0), (6.0, -1.8, 0.5)), ((2.0, 1.8, -4.0), (6.0, 2.0, 0.5))):
        add_box(tree, lo, hi)
    goal = (4.0, 0.0, -1.5)
    world = world_of(tree, START, goal)
    assert world.valid_point(*goal)
    for staged in (True, False):
        result = OmplPlanner(shipped_settings.planner(staged=staged)).plan(START, goal, world, 0.3)
        assert isinstance(result, PlanningFailure), result
        assert result.kind in (FailureKind.NO_PATH_FOUND, FailureKind.GOAL_OCCUPIED), result
    solid = free_tree(radius_m=5.5)
    add_box(solid, (3.0, -2.0, -4.0), (5.0, 2.0, 0.5))
    result = OmplPlanner(SETTINGS).plan(START, goal, world_of(solid, START, goal), 0.3)
    assert result.kind == FailureKind.GOAL_OCCUPIED


def test_unknown_just_ahead_blocks_unknown_far_away_does_not():
    seen_near = free_tree(radius_m=4.5)
    far_goal = (9.0, 0.0, -1.5)  # 9 m ahead, in space the camera never saw
    world = world_of(seen_near, START, far_goal)
    assert world.valid_point(*far_goal)
    path = OmplPlanner(SETTINGS).plan(START, far_goal, world, BUDGET_S)
    assert isinstance(path, Path) and path.source == "straight"
    blind = free_tree(radius_m=1.0)  # seen only around the vehicle
    world = world_of(blind, START, far_goal)
    result = OmplPlanner(SETTINGS).plan(START, far_goal, world, 0.3)
    assert isinstance(result, PlanningFailure) and result.kind in KINDS
    assert result.kind != FailureKind.START_OCCUPIED


def test_goal_beyond_the_state_box_gives_an_intermediate_goal():
    tree = free_tree(radius_m=5.0)
    goal = (40.0, 0.0, -1.5)
    settings = shipped_settings.planner(state_box_m=(8.0, 8.0, 4.0))
    world = world_of(tree, START, goal, settings=settings)
    path = OmplPlanner(settings).plan(START, goal, world, BUDGET_S)
    assert isinstance(path, Path)
    assert path.goal[0] < 8.0 and abs(path.goal[1]) < 1e-9
    assert world.bounds.contains(path.goal)[0]


def test_refine_is_never_longer_nor_invalid(wall):
    _, world = wall
    for name in OMPL_PLANNERS:
        planner = make_planner(name, SETTINGS)
        first = planner.plan(START, GOAL, world, BUDGET_S)
        assert isinstance(first, Path)
        detour = Path((START, (0.5, 4.0, -1.5), (1.5, 2.5, -1.5), (4.7, 2.5, -1.5), GOAL))
        assert world.path_valid(detour.points)
        for path in (first, detour):
            better = planner.refine(path, world, 0.25)
            if better is not None:
                assert better.length_m < 0.98 * path.length_m
                assert better.points[0] == path.points[0] and better.goal == path.goal
                assert world.path_valid(better.points)
        assert planner.refine(detour, world, 0.25) is not None, name
        planner.close()


def test_dense_field_without_the_near_rule():
    """The simulated camera's map of the thesis's clutter: a first path in the feasible
    budget, valid, and collision-free for fcl."""
    rig = dense_field_rig()
    m = rig.pipeline.map
    goal = (18.0, 0.0, -1.5)
    world = CollisionWorld.from_export(
        m.export(1.5), bounds=state_box(DENSE_VEHICLE, goal, SETTINGS), half_extents=HALF)
    planner = OmplPlanner(SETTINGS)
    path = planner.plan(DENSE_VEHICLE, goal, world, 0.3)
    assert isinstance(path, Path), path
    assert path.goal == goal and world.path_valid(path.points)
    checker = FclBoxChecker(fcl_octree(m.snapshot(1.5)), HALF)
    samples = world._samples(path.points)[0]
    assert not any(checker.collides(p) for p in samples)
    better = planner.refine(path, world, 0.25)
    print(f"\ndense field: {path.source} {path.compute_ms:.1f} ms {path.length_m:.2f} m; "
          f"refine {'none' if better is None else f'{better.compute_ms:.0f} ms'}"
          f"{'' if better is None else f' {better.length_m:.2f} m'}")


def test_dense_field_with_the_near_rule():
    """With unknown blocked within 3.5 m (the airframe's box checked against it), the
    planner returns a valid path or a named failure; it finds one most of the time."""
    m = dense_field_rig().pipeline.map
    goal = (18.0, 0.0, -1.5)
    airframe = math.hypot(0.3, 0.3)
    world = CollisionWorld.from_export(
        m.export(1.5), bounds=state_box(DENSE_VEHICLE, goal, SETTINGS), half_extents=HALF,
        near_center=DENSE_VEHICLE, near_radius_m=NEAR_M,
        near_half_extents=(airframe, airframe, 0.15))
    results = [OmplPlanner(SETTINGS).plan(DENSE_VEHICLE, goal, world, 0.3) for _ in range(4)]
    for r in results:
        if isinstance(r, Path):
            assert world.path_valid(r.points)
        else:
            assert r.kind in KINDS
    assert any(isinstance(r, Path) for r in results)


def test_resolution_matches_the_scenes():
    assert RES == 0.1 and SETTINGS.check_step_m <= RES / 2


def test_paths_keep_a_voxel_to_spare_where_there_is_room():
    # Through the 2 m gap, the attempt with the spare voxel (half the feasible budget) finds
    # its path on most seeds, and the planner falls back to the true box on the others.
    # Modelled compute time makes each seed's outcome the same on every run.
    roomy = 0
    for seed in range(1, 11):
        world = world_of(wall_with_gap(), START, GOAL, meter=ModelMeter(seed))
        path = OmplPlanner(SETTINGS).plan(START, GOAL, world, BUDGET_S)
        assert isinstance(path, Path) and _through_gap(path.points)
        assert world.path_valid(path.points)
        roomy += world.padded().path_valid(path.points)
    assert roomy >= 7


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_gap_only_the_true_box_fits_through_is_still_passed(seed):
    # 1.3 m: about 0.2 m of room for the box's centre, none once grown by a voxel. Planned
    # on modelled compute time, so each seed's outcome is the same on every run.
    world = world_of(wall_with_gap(gap=(1.5, 2.8)), START, GOAL, meter=ModelMeter(seed))
    assert not world.padded().motion_valid((3.1, 2.15, -1.5), (3.1, 2.15, -1.5))
    path = OmplPlanner(SETTINGS).plan(START, GOAL, world, BUDGET_S)
    assert isinstance(path, Path), path
    assert world.path_valid(path.points) and _through_gap(path.points)


def test_refining_a_path_that_ends_where_it_starts_gives_nothing_not_a_crash(wall):
    """The rest of a path can shrink to its goal twice over; OMPL's informed sampler raised
    'The transformation is not up to date in the PHS class' on such ends."""
    _, world = wall
    for name in OMPL_PLANNERS:
        planner = make_planner(name, SETTINGS)
        assert planner.refine(Path((GOAL, GOAL)), world, 0.25) is None, name
        planner.close()
