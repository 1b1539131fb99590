"""The fcl octree built from a snapshot agrees with the map's own box query."""

from __future__ import annotations

import fcl_map
import numpy as np
import pytest
from fcl_map import FclBoxChecker, char_values, fcl_box_collides, fcl_octree
from map_scenes import crossing_map

from avoidd.mapping.occupancy import Occupancy

fcl = pytest.importorskip("fcl")

SENSOR = np.array([0.0, 0.0, -1.0])
DRONE = np.array([0.25, 0.25, 0.1])


@pytest.fixture(scope="module")
def mapped():
    m = crossing_map(SENSOR)
    return m, m.snapshot(0.0)


def test_occupied_collides_free_does_not(mapped):
    m, snap = mapped
    tree = fcl_octree(snap)
    wall, free, unknown = SENSOR + [4.1, 0, 0], SENSOR + [1.2, -0.5, 0], SENSOR + [4.6, 0, 0]
    assert m.state_of_box(wall, DRONE) == Occupancy.OCCUPIED
    assert fcl_box_collides(tree, wall, DRONE)
    assert fcl_box_collides(tree, wall, DRONE, yaw_rad=0.7)
    assert m.state_of_box(free, DRONE) == Occupancy.FREE
    assert not fcl_box_collides(tree, free, DRONE)
    # fcl counts unknown as free: the planner must check unknown some other way.
    assert m.state_of_box(unknown, DRONE) == Occupancy.UNKNOWN
    assert not fcl_box_collides(tree, unknown, DRONE)


def test_whole_file_gives_a_wrong_tree(mapped):
    m, snap = mapped
    good = fcl_octree(snap)
    whole = char_values(snap.binary, fcl_map._char_unsigned)
    bad = fcl.OcTree(snap.resolution_m, whole)
    boxes = np.random.default_rng(5).uniform([-1, -3, -3], [5, 3, 1], (400, 3))
    truth = [m.state_of_box(c, DRONE) == Occupancy.OCCUPIED for c in boxes]
    assert sum(truth) > 20
    assert [fcl_box_collides(good, c, DRONE) for c in boxes] == truth
    assert [fcl_box_collides(bad, c, DRONE) for c in boxes] != truth
    assert not fcl_box_collides(bad, SENSOR + [4.1, 0, 0], DRONE)


def test_fcl_agrees_with_the_box_query(mapped):
    """fcl hit => map OCCUPIED (the map also counts voxels that only touch the box, so it is
    the more conservative); map OCCUPIED one voxel inside the box => fcl hit."""
    m, snap = mapped
    tree = fcl_octree(snap)
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(1500):
        c = rng.uniform([-1, -3, -3], [5, 3, 1])
        h = rng.uniform(0.15, 0.6, 3)
        yaw = rng.uniform(-np.pi, np.pi) if rng.random() < 0.3 else 0.0
        collides = FclBoxChecker(tree, h).collides(c, yaw)
        hits += collides
        if yaw == 0.0:
            if collides:
                assert m.state_of_box(c, h) == Occupancy.OCCUPIED, (c, h)
            if m.state_of_box(c, h - 0.1) == Occupancy.OCCUPIED:
                assert collides, (c, h)
        elif collides:  # a yawed box lies inside its axis-aligned bounding box
            r = np.abs([[np.cos(yaw), np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
            assert m.state_of_box(c, r @ h) == Occupancy.OCCUPIED, (c, h, yaw)
    assert hits > 100


class _UnsignedCharFcl:
    """fcl as built where C char is unsigned (aarch64): its vector<char> conversion refuses
    values below 0 with OverflowError, as the Cython binding does there."""

    def __init__(self) -> None:
        self.streams: list[list[int]] = []

    def OcTree(self, resolution: float, data: list[int]):  # noqa: N802 (fcl's name)
        if any(not 0 <= v <= 255 for v in data):
            raise OverflowError("can't convert negative value to char")
        self.streams.append(data)
        return resolution


@pytest.mark.parametrize("guess", [False, True])
def test_the_stream_reaches_an_unsigned_char_fcl_as_its_bytes(mapped, monkeypatch, guess):
    _, snap = mapped
    stream = fcl_map.data_stream(snap.binary)
    assert max(stream) > 127  # else signedness would not matter
    fake = _UnsignedCharFcl()
    monkeypatch.setattr(fcl_map, "fcl", fake)
    monkeypatch.setattr(fcl_map, "_char_unsigned", guess)
    fcl_octree(snap)
    fcl_octree(snap)
    assert fake.streams == [list(stream), list(stream)]
    assert fcl_map._char_unsigned


def test_char_values_keep_the_bits_either_way():
    raw = bytes(range(256))
    assert bytes(v & 0xFF for v in char_values(raw, False)) == raw
    assert min(char_values(raw, False)) == -128 and char_values(raw, True) == list(raw)
