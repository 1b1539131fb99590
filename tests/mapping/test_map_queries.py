"""Point and box queries against a mapped wall, and occupied_centres."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shipped_settings
from map_scenes import Box, frame, wall_x

from avoidd.mapping.keys import box_voxel_centres
from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.occupancy import Occupancy

SENSOR = np.array([0.0, 0.0, -1.0])
FLOOR = Box(np.array([-10.0, -10.0, 0.03]), np.array([10.0, 10.0, 0.2]))
DRONE = np.array([0.25, 0.25, 0.1])


@pytest.fixture(scope="module")
def m() -> LocalMap:
    lm = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    for i in range(5):
        lm.insert(frame(SENSOR, [wall_x(3.03), FLOOR]), SENSOR, i / 30)
    return lm


def by_voxels(m: LocalMap, center, half) -> Occupancy:
    """The definition, voxel by voxel: what state_of_box must agree with."""
    c, h = np.asarray(center, float), np.asarray(half, float)
    labels = m.tree.getLabels(box_voxel_centres(c - h, c + h, m.settings.resolution_m))
    if (labels == Occupancy.OCCUPIED).any():
        return Occupancy.OCCUPIED
    return Occupancy.UNKNOWN if (labels == Occupancy.UNKNOWN).any() else Occupancy.FREE


def test_point_states(m):
    assert m.state_at(SENSOR + [3.05, 0.0, 0.0]) == Occupancy.OCCUPIED
    assert m.state_at(SENSOR + [1.5, 0.0, 0.0]) == Occupancy.FREE
    assert m.state_at(SENSOR + [3.5, 0.0, 0.0]) == Occupancy.UNKNOWN
    assert m.state_at(SENSOR + [-1.0, 0.0, 0.0]) == Occupancy.UNKNOWN


def test_box_states(m):
    assert m.state_of_box(SENSOR + [1.5, 0, 0], DRONE) == Occupancy.FREE
    assert m.state_of_box(SENSOR + [3.1, 0, 0], DRONE) == Occupancy.OCCUPIED
    assert m.state_of_box(SENSOR + [3.6, 0, 0], DRONE) == Occupancy.UNKNOWN
    # Half in seen-free space, half behind the sensor (never seen): unknown.
    assert m.state_of_box(SENSOR + [0.0, 0, 0], DRONE) == Occupancy.UNKNOWN
    # Free but touching the wall's voxels: occupied (touching counts).
    assert m.state_of_box(SENSOR + [2.75, 0, 0], DRONE) == Occupancy.OCCUPIED
    assert m.state_of_box(SENSOR + [2.7, 0, 0], DRONE) == Occupancy.FREE


def test_box_states_match_the_voxel_definition(m):
    rng = np.random.default_rng(7)
    seen = set()
    for i in range(600):
        c = rng.uniform([-1, -4, -3], [5, 4, 1]) + SENSOR
        h = rng.uniform(0.05, 0.6, 3)
        if i % 2:
            c, h = np.round(c, 1), np.round(h, 1) + 0.1  # faces on voxel boundaries
        state = m.state_of_box(c, h)
        assert state == by_voxels(m, c, h), (c, h)
        seen.add(state)
    assert seen == set(Occupancy)


def test_occupied_centres_whole_and_boxed(m):
    allc = m.occupied_centres()
    assert allc.shape[1] == 3 and len(allc) > 1000
    lo, hi = np.array([2.0, -1.0, -2.0]), np.array([4.0, 1.0, -0.5])
    boxed = m.occupied_centres(lo, hi)
    expect = allc[np.all((allc >= lo) & (allc <= hi), axis=1)]
    np.testing.assert_allclose(boxed, expect)
    assert np.all(m.tree.getLabels(allc[::10]) == Occupancy.OCCUPIED)
    with pytest.raises(ValueError):
        m.occupied_centres(lo, None)


def test_pruned_occupied_nodes_come_out_as_voxels():
    """A solid 0.8 m block inserted as hits prunes into big leaves; centres stay 0.1 m."""
    lm = LocalMap(shipped_settings.local_map())
    block = box_voxel_centres(np.array([1.61, 0.01, 0.01]), np.array([2.39, 0.79, 0.79]), 0.1)
    assert len(block) == 512
    lm.insert(block, np.array([0.0, 0.4, 0.4]), 0.0)
    assert any(leaf.getSize() > 0.15 and lm.tree.isNodeOccupied(leaf)
               for leaf in lm.tree.begin_leafs())
    got = lm.occupied_centres()
    np.testing.assert_allclose(np.unique(np.round(got, 3), axis=0), np.round(block, 3))


def test_memory_counts_are_positive_and_consistent(m):
    assert m.num_leaves > 0
    assert m.memory_bytes >= m.num_leaves * 16


def test_the_vehicle_box_marks_unknown_free_and_keeps_what_was_seen_occupied():
    """The box sits on the position estimate and is wider than the airframe: a pole beside
    the vehicle stays in the map, the unseen space around the vehicle becomes free."""
    settings = replace(shipped_settings.local_map(), vehicle_clear_half_m=(0.6, 0.6, 0.4))
    lm = LocalMap(settings, center_world=SENSOR)
    for i in range(5):
        lm.insert(frame(SENSOR, [wall_x(3.03)]), SENSOR, i / 30)
    wall, behind = SENSOR + [3.05, 0.0, 0.0], SENSOR + [3.25, 0.0, 0.0]
    assert lm.state_at(wall) == Occupancy.OCCUPIED
    assert lm.state_at(behind) == Occupancy.UNKNOWN
    lm.clear_vehicle_box(SENSOR + [2.7, 0.0, 0.0])
    assert lm.state_at(wall) == Occupancy.OCCUPIED
    assert lm.state_at(behind) == Occupancy.FREE
