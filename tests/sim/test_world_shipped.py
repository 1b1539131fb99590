"""The worlds shipped in worlds/: they load, say what they test, and are what they claim."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from avoidd.sim.world import World, load_world

WORLDS = Path(__file__).parents[2] / "worlds"
NAMES = ["single_obstacle", "walking_people", "dense_field", "narrow_corridor", "factory_line"]


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    u = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + u[:, None] * ab), axis=1)


def _gap(p: np.ndarray, q: np.ndarray) -> float:
    """Distance between two disjoint convex polygons: a vertex of one to an edge of the other."""
    best = np.inf
    for poly, other in ((p, q), (q, p)):
        for a, b in zip(other, np.roll(other, -1, axis=0)):
            best = min(best, float(_segment_distance(poly, a, b).min()))
    return best


@pytest.mark.parametrize("name", NAMES)
def test_shipped_world_loads_and_explains_itself(name: str) -> None:
    path = WORLDS / f"{name}.yaml"
    header = path.read_text().splitlines()[0]
    assert header.startswith(f"# {name}:"), header
    world = load_world(path)
    assert world.name == name
    assert world.home.lat_deg == pytest.approx(45.0628)
    # the vehicle starts clear of everything
    assert world.box_clearance([0.0, 0.0, -2.5], [0.3, 0.3, 0.15], 0.0, 0.0) > 1.0


def _load(name: str) -> World:
    return load_world(WORLDS / f"{name}.yaml")


def test_single_obstacle_blocks_the_straight_line() -> None:
    w = _load("single_obstacle")
    assert w.box_clearance([8.0, 0.0, -2.5], [0.3, 0.3, 0.15], 0.0, 0.0) < 0.0


def test_walking_people_cross_the_line() -> None:
    w = _load("walking_people")
    speeds = sorted(m.speed_m_s for m in w.spec.moving)
    assert speeds == [0.8, 1.2]
    east = np.array([[w.moving_positions(t)[m.name][1] for m in w.spec.moving]
                     for t in np.arange(0.0, 30.0, 0.5)])
    assert (east.min(axis=0) < -3.0).all() and (east.max(axis=0) > 3.0).all()


def test_dense_field_always_leaves_a_gap() -> None:
    w = _load("dense_field")
    outlines = w.outlines_at(0.0)
    assert 15 <= len(outlines) <= 25
    north = np.concatenate([o[:, 0] for o in outlines])
    assert north.min() >= 3.0 and north.max() <= 18.0
    gaps = [_gap(p, q) for p, q in itertools.combinations(outlines, 2)]
    assert min(gaps) >= 1.5


def test_narrow_corridor_is_two_metres_wide() -> None:
    w = _load("narrow_corridor")
    outlines = w.outlines_at(0.0)
    east_wall, west_wall = outlines[0:3], outlines[3:6]
    width = min(_gap(p, q) for p in east_wall for q in west_wall)
    assert width == pytest.approx(2.0, abs=0.01)
    # on the centre line, in both legs, the walls are 1 m away on each side
    for point in ([6.0, 0.0, -2.0], [12.6, 1.5, -2.0]):
        assert w.distance_to_surface(np.array([point]), 0.0)[0] == pytest.approx(1.0, abs=0.01)
    # the straight line north is blocked after the bend
    assert min(w.box_clearance([n, 0.0, -2.0], [0.3, 0.3, 0.15], 0.0, 0.0)
               for n in np.arange(10.0, 18.0, 0.2)) < 0.0


def test_factory_line_is_indoors() -> None:
    w = _load("factory_line")
    assert w.spec.ceiling_m == 4.0
    d = w.distance_to_surface(np.array([[0.0, 0.0, -2.0]]), 0.0)
    assert d[0] == pytest.approx(2.0, abs=1e-4)  # floor and ceiling 2 m away
    for north in (-3.5, 27.5):  # walls close both ends of the hall
        assert w.box_clearance([north, 0.0, -2.0], [0.3, 0.3, 0.15], 0.0, 0.0) < 0.5
