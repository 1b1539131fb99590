"""The dilated grid is a conservative, vectorised stand-in for the box query."""

from __future__ import annotations

import time

import numpy as np
import pytest
from map_scenes import crossing_map

from avoidd.mapping.dilated_grid import DilatedGrid, _dilate
from avoidd.mapping.occupancy import Occupancy

SENSOR = np.array([0.0, 0.0, -1.0])
DRONE = np.array([0.25, 0.25, 0.1])


@pytest.fixture(scope="module")
def mapped():
    m = crossing_map(SENSOR)
    return m, DilatedGrid.from_snapshot(m.snapshot(0.0), DRONE)


def test_free_cells_are_free_boxes_and_free_boxes_with_margin_are_free(mapped):
    m, grid = mapped
    pts = np.random.default_rng(2).uniform([-1, -4, -3], [5, 4, 1], (3000, 3)) + SENSOR
    free = grid.is_free(pts)
    assert 50 < free.sum() < len(pts)
    for p, f in zip(pts, free):
        if f:
            assert m.state_of_box(p, DRONE) == Occupancy.FREE, p
        elif m.state_of_box(p, DRONE + 0.2) == Occupancy.FREE:
            raise AssertionError(f"{p} is free with a 0.2 m margin but the grid blocks it")


def test_unknown_and_outside_are_not_free(mapped):
    m, grid = mapped
    assert grid.free.shape == (200, 200, 80)
    assert not grid.is_free(SENSOR + [4.6, 0, 0])[0]      # behind the wall: unknown
    assert not grid.is_free(SENSOR + [-0.5, 0, 0])[0]     # behind the camera: unknown
    assert not grid.is_free(np.array([[50.0, 0.0, 0.0], [0, 0, 9.0]])).any()
    assert grid.is_free(SENSOR + [1.2, -0.5, 0])[0]


def test_dilation_matches_brute_force_with_blocked_edges():
    rng = np.random.default_rng(4)
    mask = rng.random((12, 10, 8)) < 0.02
    r = (1, 2, 0)
    padded = np.pad(mask, [(a, a) for a in r], constant_values=True)
    expect = np.zeros_like(mask)
    for i in range(2 * r[0] + 1):
        for j in range(2 * r[1] + 1):
            expect |= padded[i:i + 12, j:j + 10, :]
    np.testing.assert_array_equal(_dilate(mask, r), expect)
    assert not expect.all()


def test_lookup_is_fast(mapped):
    _, grid = mapped
    pts = np.random.default_rng(0).uniform([-10, -10, -5], [10, 10, 3], (200_000, 3))
    grid.is_free(pts)
    start = time.perf_counter()
    grid.is_free(pts)
    assert (time.perf_counter() - start) / len(pts) < 1e-6  # ~0.2 us; slack for loaded CI
