"""Rays from the sensor: a wall 3 m ahead is occupied, the space before it free, behind unknown."""

from __future__ import annotations

import numpy as np
import pytest
import shipped_settings

from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.occupancy import Occupancy

SENSOR = np.array([0.0, 0.0, -1.5])


def plane_points(x_m: float, half_y: float = 1.5, half_z: float = 1.0,
                 step: float = 0.05) -> np.ndarray:
    """Points on the plane x = `x_m` (NED), in a patch centred ahead of the sensor."""
    ys = np.arange(-half_y, half_y + 1e-9, step)
    zs = np.arange(-half_z, half_z + 1e-9, step)
    yy, zz = np.meshgrid(ys, zs)
    return np.stack([np.full(yy.size, x_m), yy.ravel(), zz.ravel()], axis=1) + [0, 0, SENSOR[2]]


@pytest.fixture(scope="module")
def wall_map() -> LocalMap:
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    for i in range(5):
        m.insert(plane_points(3.0), SENSOR, i / 30)
    return m


def test_occupied_voxels_lie_on_the_wall(wall_map):
    occ = wall_map.occupied_centres()
    assert len(occ) > 500
    assert np.all(np.abs(occ[:, 0] - 3.0) <= 0.1 + 1e-9)
    # Every voxel of the patch's inner part is occupied.
    for y in np.arange(-1.35, 1.36, 0.1):
        for z in np.arange(-0.85, 0.86, 0.1):
            assert wall_map.state_at(np.array([3.05, y, SENSOR[2] + z])) == Occupancy.OCCUPIED


def test_free_between_sensor_and_wall(wall_map):
    for x in np.arange(0.25, 2.9, 0.1):
        for y, z in [(0.0, 0.0), (0.5, 0.3), (-0.8, -0.5)]:
            # Stay on the rays' side of the patch: scale the lateral offset with depth.
            p = SENSOR + np.array([x, y * x / 3.0, z * x / 3.0])
            assert wall_map.state_at(p) == Occupancy.FREE, p
    assert wall_map.state_of_box(SENSOR + [1.5, 0, 0], [0.3, 0.2, 0.1]) == Occupancy.FREE


def test_behind_the_wall_is_unknown_not_free(wall_map):
    assert len(wall_map.occupied_centres([3.11, -5, -5], [10, 5, 5])) == 0
    for x in np.arange(3.25, 5.0, 0.1):
        assert wall_map.state_at(SENSOR + [x, 0.0, 0.0]) == Occupancy.UNKNOWN
    assert wall_map.state_of_box(SENSOR + [4.0, 0, 0], [0.3, 0.3, 0.3]) == Occupancy.UNKNOWN


def test_rays_beyond_max_range_carve_free_space_but_insert_no_hit():
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    m.insert(plane_points(7.0, half_y=0.5, half_z=0.5), SENSOR, 0.0)
    assert len(m.occupied_centres()) == 0
    assert m.state_at(SENSOR + [4.75, 0, 0]) == Occupancy.FREE
    assert m.state_at(SENSOR + [5.25, 0, 0]) == Occupancy.UNKNOWN
    assert m.state_at(SENSOR + [7.05, 0, 0]) == Occupancy.UNKNOWN


def test_non_finite_points_are_dropped():
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    pts = plane_points(3.0, half_y=0.2, half_z=0.2)
    pts[::7] = np.nan
    pts[1::7, 0] = np.inf
    stats = m.insert(pts, SENSOR, 0.0)
    assert stats.points == len(pts) - len(pts[::7]) - len(pts[1::7])
    assert m.num_leaves > 0 and stats.ms > 0
    assert np.all(np.isfinite(m.occupied_centres()))


def test_empty_frame_is_harmless():
    m = LocalMap(shipped_settings.local_map())
    stats = m.insert(np.empty((0, 3)), SENSOR, 0.0)
    assert stats.points == 0 and m.num_leaves == 0
    assert m.state_at(SENSOR) == Occupancy.UNKNOWN
