"""The collision world: exact leaves, conservative against fcl and the map's own box query,
and not absurdly so."""

from __future__ import annotations

import time

import numpy as np
import octomap
import pytest
from fcl_map import FclBoxChecker, fcl_octree
from planning_scenes import (
    DENSE_VEHICLE,
    HALF,
    NEAR_M,
    RES,
    SETTINGS,
    add_box,
    bounds_around,
    dense_field_rig,
    free_tree,
    snapshot_of,
    wall_with_gap,
    world_of,
)

from avoidd.mapping.keys import box_key_range, box_voxel_centres
from avoidd.mapping.leaves_stream import stream_leaves
from avoidd.mapping.occupancy import Occupancy
from avoidd.planning.collision import Bounds, CollisionWorld

START = (0.0, 0.0, -1.5)
DRONE_HALF = np.array(SETTINGS.box_size_m) / 2


@pytest.fixture(scope="module")
def dense():
    rig = dense_field_rig()
    m = rig.pipeline.map
    export = m.export(1.5)
    bounds = bounds_around(DENSE_VEHICLE)
    world = CollisionWorld.from_export(export, bounds=bounds, half_extents=HALF,
                                       near_center=DENSE_VEHICLE, near_radius_m=NEAR_M)
    return m, export, world


def _leaf_rows(tree: octomap.OcTree) -> list[tuple]:
    rows = []
    for leaf in tree.begin_leafs():
        n = round(leaf.getSize() / RES)
        first = np.rint((leaf.getCoordinate() - n * RES / 2) / RES).astype(int)
        rows.append((*first.tolist(), n, tree.isNodeOccupied(leaf)))
    return sorted(rows)


def test_the_stream_parser_finds_exactly_the_trees_leaves(dense):
    m, export, _ = dense
    for tree in (m.tree, wall_with_gap()):
        first, size, log_odds = stream_leaves(tree.write())
        parsed = sorted(zip(*first.T.tolist(), size.tolist(), (log_odds >= 0).tolist()))
        assert parsed == _leaf_rows(tree)
    empty = octomap.OcTree(RES)
    assert len(stream_leaves(empty.write())[0]) == 0
    with pytest.raises(ValueError):
        stream_leaves(empty.writeBinary())


def test_build_time_on_the_dense_field(dense):
    """Printed, not asserted: ~15-25 ms for 30-50k leaves on this machine."""
    m, export, _ = dense
    bounds = bounds_around(DENSE_VEHICLE)
    tree = m.tree
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        CollisionWorld.from_tree(tree, resolution_m=RES, bounds=bounds, half_extents=HALF,
                                 near_center=DENSE_VEHICLE, near_radius_m=NEAR_M)
        times.append((time.perf_counter() - t0) * 1e3)
    t0 = time.perf_counter()
    CollisionWorld.from_export(export, bounds=bounds, half_extents=HALF,
                               near_center=DENSE_VEHICLE, near_radius_m=NEAR_M)
    export_ms = (time.perf_counter() - t0) * 1e3
    print(f"\nfrom_tree on {tree.getNumLeafNodes()} leaves, 20x20x4 m, near {NEAR_M} m: "
          f"min {min(times):.1f} ms, median {np.median(times):.1f} ms; "
          f"from_export {export_ms:.1f} ms")


def test_valid_states_are_collision_free_for_fcl_at_any_yaw(dense):
    m, _, world = dense
    fcl_tree = fcl_octree(m.snapshot(1.5))
    yawfree, drone = FclBoxChecker(fcl_tree, HALF), FclBoxChecker(fcl_tree, DRONE_HALF)
    rng = np.random.default_rng(3)
    points = rng.uniform(world.bounds.lo, world.bounds.hi, (6000, 3))
    valid = world.valid(points)
    assert valid.sum() > 500
    for p in points[valid]:
        assert not yawfree.collides(p), p
        assert not drone.collides(p, rng.uniform(-np.pi, np.pi)), p
    free_of_occupied = ~world.occupied(points)
    for p in points[free_of_occupied][:1500]:
        assert not yawfree.collides(p), p


def test_the_round_footprint_is_collision_free_for_fcl_at_every_yaw(dense):
    # round_xy: the disc the drone box sweeps as it turns, not the square around it.
    m, export, square = dense
    world = CollisionWorld.from_export(export, bounds=bounds_around(DENSE_VEHICLE),
                                       half_extents=HALF, near_center=DENSE_VEHICLE,
                                       near_radius_m=NEAR_M, round_xy=True)
    drone = FclBoxChecker(fcl_octree(m.snapshot(1.5)), DRONE_HALF)
    rng = np.random.default_rng(6)
    points = rng.uniform(world.bounds.lo, world.bounds.hi, (20000, 3))
    valid, valid_square = world.valid(points), square.valid(points)
    assert not np.any(valid_square & ~valid)  # the disc lies inside the square
    gained = points[valid & ~valid_square]
    assert len(gained) > 20  # ... and leaves room the square's corners took
    yaws = np.linspace(0.0, np.pi / 2, 7)
    for p in np.vstack([gained, points[valid][:400]]):
        for yaw in yaws:
            assert not drone.collides(p, yaw), (p, yaw)


def test_valid_near_the_vehicle_means_seen_free_for_the_map(dense):
    """Inside the near radius a valid state's box touches seen-free voxels only (the
    vehicle's own box excepted: it counts as seen-free)."""
    m, _, world = dense
    reach = np.floor((HALF + SETTINGS.check_step_m / 2) / RES).astype(int) + 1
    here = np.floor(np.array(DENSE_VEHICLE) / RES).astype(int)
    rng = np.random.default_rng(4)
    points = np.array(DENSE_VEHICLE) + rng.uniform(-NEAR_M, NEAR_M, (4000, 3)) * [1, 1, 0.6]
    near = np.linalg.norm(points - DENSE_VEHICLE, axis=1) <= NEAR_M
    checked = 0
    for p in points[near & world.valid(points)]:
        k_lo, k_hi = box_key_range(p - HALF, p + HALF, RES)
        if np.all(k_lo <= here + reach) and np.all(k_hi >= here - reach):
            continue
        assert m.state_of_box(p, HALF) == Occupancy.FREE, p
        checked += 1
    assert checked > 50


def test_not_absurdly_conservative(dense):
    """Where fcl finds the box 0.3 m clear of obstacles, the world agrees."""
    m, _, world = dense
    clear = FclBoxChecker(fcl_octree(m.snapshot(1.5)), HALF + 0.3)
    rng = np.random.default_rng(5)
    points = rng.uniform(world.bounds.lo, world.bounds.hi, (3000, 3))
    points = points[[not clear.collides(p) for p in points]]
    assert len(points) > 1000
    assert np.mean(~world.occupied(points)) > 0.99


def test_near_rule_is_not_absurdly_conservative():
    """Where every voxel a 0.3 m bigger box touches is seen free, the state is valid. (The
    simulated camera's dense-field map has almost no such space near the vehicle: pixels
    without a return carve nothing, so most of the near space stays unknown.)"""
    tree = wall_with_gap()
    world = world_of(tree, START, (6.0, 0.0, -1.5))
    rng = np.random.default_rng(8)
    points = np.array(START) + rng.uniform(-NEAR_M, NEAR_M, (1500, 3)) * [1, 1, 0.5]
    points = points[np.linalg.norm(points - START, axis=1) <= NEAR_M]
    seen = [p for p in points
            if np.all(np.array(tree.getLabels(box_voxel_centres(p - HALF - 0.3, p + HALF + 0.3,
                                                                RES))) == 0)]
    assert len(seen) > 200
    assert np.mean(world.valid(np.array(seen))) > 0.95


def test_hand_built_wall_against_fcl():
    tree = wall_with_gap()
    world = world_of(tree, START, (6.0, 0.0, -1.5))
    checker = FclBoxChecker(fcl_octree(snapshot_of(tree)), HALF)
    rng = np.random.default_rng(6)
    points = rng.uniform(world.bounds.lo, world.bounds.hi, (3000, 3))
    for p in points[world.valid(points)]:
        assert not checker.collides(p), p
    assert world.valid_point(1.5, 0.0, -1.5)
    assert not world.valid_point(3.1, 0.0, -1.5)  # in the wall
    assert not world.valid_point(2.5, 0.0, -1.5)  # the box would touch it
    assert world.valid_point(3.1, 2.5, -1.5)  # in the gap


def test_unknown_blocks_near_the_vehicle_only():
    """Seen-free space only around the start: unknown 1.5 m ahead is blocked, unknown 6 m
    ahead (beyond the near radius) is not."""
    tree = free_tree(radius_m=1.2)
    world = world_of(tree, START, (8.0, 0.0, -1.5))
    assert world.valid_point(*START)
    assert not world.valid_point(1.5, 0.0, -1.5)
    assert world.valid_point(6.0, 0.0, -1.5)
    assert not world.motion_valid(START, (6.0, 0.0, -1.5))
    without = CollisionWorld.from_tree(tree, resolution_m=RES, bounds=world.bounds,
                                       half_extents=HALF)
    assert without.valid_point(1.5, 0.0, -1.5)
    assert without.motion_valid(START, (6.0, 0.0, -1.5))


def test_scalar_and_vector_checks_agree(dense):
    _, _, world = dense
    rng = np.random.default_rng(7)
    points = rng.uniform(world.bounds.lo - 0.5, world.bounds.hi + 0.5, (3000, 3))
    assert [world.valid_point(*p) for p in points] == world.valid(points).tolist()


def test_path_queries():
    tree = free_tree(radius_m=5.0)
    add_box(tree, (3.0, -1.0, -2.5), (3.2, 1.0, -0.5))
    world = world_of(tree, START, (6.0, 0.0, -1.5))
    line = [START, (6.0, 0.0, -1.5)]
    assert not world.motion_valid(*line) and not world.path_valid(line)
    hit = world.first_blocked_m(line)
    assert hit is not None and 2.0 < hit < 3.0  # the box reaches ~0.67 m past its half size
    assert world.first_blocked_m(line, max_m=1.5) is None
    assert world.seen_free_m(line) == pytest.approx(hit, abs=0.06)
    around = [START, (1.5, 2.5, -1.5), (4.5, 2.5, -1.5), (5.0, 0.0, -1.5)]
    assert world.path_valid(around) and world.first_blocked_m(around) is None
    assert world.seen_free_m(around) == pytest.approx(sum(
        np.linalg.norm(np.subtract(b, a)) for a, b in zip(around, around[1:])))


def test_repair_finds_the_nearest_valid_state():
    tree = free_tree(radius_m=5.0)
    add_box(tree, (2.0, -0.3, -1.8), (2.6, 0.3, -1.2))
    world = world_of(tree, START, (6.0, 0.0, -1.5))
    inside = (2.3, 0.0, -1.5)
    fixed = world.repair(inside, 1.5)
    assert fixed is not None and world.valid_point(*fixed)
    assert np.linalg.norm(np.subtract(fixed, inside)) <= 1.5
    assert world.repair(inside, 0.3) is None
    assert world.repair(START, 1.0) == START


def test_reachable_is_false_only_when_cut_off():
    tree = free_tree(radius_m=5.0)
    world = world_of(tree, START, (3.0, 0.0, -1.5))
    assert world.reachable(START, (3.0, 0.0, -1.5))
    room = free_tree(radius_m=5.0)
    for lo, hi in (((2.0, -2.0, -4.0), (2.2, 2.0, 0.5)), ((5.8, -2.0, -4.0), (6.0, 2.0, 0.5)),
                   ((2.0, -2.0, -4.0), (6.0, -1.8, 0.5)), ((2.0, 1.8, -4.0), (6.0, 2.0, 0.5))):
        add_box(room, lo, hi)
    world = world_of(room, START, (4.0, 0.0, -1.5), near_m=0.0)
    assert world.valid_point(4.0, 0.0, -1.5)
    assert not world.reachable(START, (4.0, 0.0, -1.5))
    assert world.reachable(START, (-3.0, 0.0, -1.5))


def test_bounds_and_fence():
    b = Bounds(np.array([-5.0, -5.0, -3.0]), np.array([5.0, 5.0, 0.0]), fence_radius_m=4.0)
    inside = b.contains(np.array([[0, 0, -1], [3.9, 0, -1], [3.5, 3.5, -1], [0, 0, 0.5]]))
    assert inside.tolist() == [True, True, False, False]
    with pytest.raises(ValueError):
        Bounds(np.array([1.0, 0, 0]), np.array([0.0, 0, 0]))


def test_the_padded_world_grows_every_obstacle_by_one_voxel():
    # Across the 2 m gap of the wall: valid states in the padded world are exactly those of
    # the world with a voxel more from either side of the gap.
    world = world_of(wall_with_gap(), START, (6.0, 0.0, -1.5))
    padded = world.padded()
    assert world.padded() is padded and padded.padded() is padded
    ys = np.round(np.arange(0.0, 5.0, RES) + RES / 2, 3)
    line = np.stack([np.full_like(ys, 3.1), ys, np.full_like(ys, -1.5)], axis=1)
    free = ys[world.valid(line)]
    roomy = ys[padded.valid(line)]
    assert len(free) >= 5
    assert list(roomy) == list(free[1:-1])
    # States that collide stay invalid, and so does unseen space near the vehicle.
    assert not padded.valid(line[~world.valid(line)]).any()
    tree = free_tree(radius_m=1.0)
    near = world_of(tree, START, (6.0, 0.0, -1.5), near_m=NEAR_M)
    assert not near.valid_point(2.5, 0.0, -1.5) and not near.padded().valid_point(2.5, 0.0, -1.5)
