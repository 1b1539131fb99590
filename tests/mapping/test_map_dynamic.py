"""Moving obstacles clear once rays see through them; static and unseen ones stay.

A 0.5 x 0.5 x 1.8 m person walks across 2.5 m in front of a 30 Hz depth camera at 1.2 m/s,
with a wall 4 m away behind it and a floor below.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shipped_settings
from map_scenes import Box, frame, walking_person, wall_x

from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.occupancy import Occupancy

RATE_HZ = 30.0
SENSOR = np.array([0.0, 0.0, -1.0])
WALL = wall_x(4.03)
FLOOR = Box(np.array([-10.0, -10.0, 0.03]), np.array([10.0, 10.0, 0.2]))
RES = 0.1
REACH_M = 4.9  # inside max_range: every such voxel in view is crossed by a ray


def grid(lo, hi) -> np.ndarray:
    axes = [np.arange(a, b, RES) + RES / 2 for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def in_view(p: np.ndarray, yaw_rad: float = 0.0) -> np.ndarray:
    """Voxel centres well inside the camera's 87 x 58 degree view and range."""
    rel = p - SENSOR
    fwd = rel[:, 0] * math.cos(yaw_rad) + rel[:, 1] * math.sin(yaw_rad)
    side = -rel[:, 0] * math.sin(yaw_rad) + rel[:, 1] * math.cos(yaw_rad)
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = (fwd > 0.3) & (np.abs(side / fwd) < 0.9) & (np.abs(rel[:, 2] / fwd) < 0.5)
    return ok & (np.linalg.norm(rel, axis=1) < REACH_M)


def overlaps(p: np.ndarray, box: Box) -> np.ndarray:
    return np.all((p + RES / 2 >= box.lo) & (p - RES / 2 <= box.hi), axis=1)


@pytest.fixture(scope="module")
def walk():
    """Run the walk once; record, per frame, what the checks need."""
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    corridor = grid((1.5, -4.0, -2.5), (3.9, 4.0, -0.2))
    corridor = corridor[in_view(corridor)]
    wall = grid((4.0, -4.0, -2.5), (4.1, 4.0, -0.2))
    wall = wall[in_view(wall)]
    last_in_person = np.full(len(corridor), -np.inf)
    worst_age, wall_lost, person_seen, ms = 0.0, [], 0, []
    for i in range(int(6.0 * RATE_HZ)):
        t = i / RATE_HZ
        person = walking_person(t, start_y_m=-3.0, speed_mps=1.2, x_m=2.5)
        inside = overlaps(corridor, person)
        last_in_person[inside] = t
        ms.append(m.insert(frame(SENSOR, [WALL, FLOOR, person]), SENSOR, t).ms)
        occupied = m.tree.getLabels(corridor) == Occupancy.OCCUPIED
        person_seen = max(person_seen, int(np.sum(occupied & inside)))
        ages = t - last_in_person[occupied & ~inside]
        worst_age = max(worst_age, float(ages.max(initial=0.0)))
        if i >= 2:
            wall_lost.append(int(np.sum(m.tree.getLabels(wall) != Occupancy.OCCUPIED)))
    return m, worst_age, wall_lost, person_seen, len(wall), ms


def test_person_is_mapped_while_there(walk):
    _, _, _, person_seen, _, _ = walk
    assert person_seen >= 30


def test_voxels_the_person_left_clear_within_a_second(walk):
    _, worst_age, _, _, _, _ = walk
    # 9 misses at 30 Hz: about 0.3 s; the requirement is 1 s.
    assert worst_age < 1.0
    assert worst_age < 0.5


def test_wall_stays_occupied_every_frame(walk):
    _, _, wall_lost, _, wall_voxels, _ = walk
    assert wall_voxels > 1000
    assert max(wall_lost) == 0


def test_clear_time_follows_the_frame_rate(walk):
    m = walk[0]
    assert m.clear_time_s == pytest.approx(9 / RATE_HZ)
    assert m.clear_time_s <= m.settings.dynamic_clear_s


def test_out_of_view_voxels_are_not_forgotten():
    """Turn away from a mapped wall for 2 s: its voxels stay, though nothing hits them."""
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    for i in range(10):
        m.insert(frame(SENSOR, [WALL]), SENSOR, i / RATE_HZ)
    wall = grid((4.0, -2.0, -2.0), (4.1, 2.0, -0.2))
    assert np.all(m.tree.getLabels(wall) == Occupancy.OCCUPIED)
    east_wall = Box(np.array([-6.0, 3.03, -4.0]), np.array([6.0, 3.2, 0.0]))
    for i in range(10, 70):
        pts = frame(SENSOR, [east_wall, WALL, FLOOR], yaw_rad=math.pi / 2)
        m.insert(pts, SENSOR, i / RATE_HZ)
    assert np.all(m.tree.getLabels(wall) == Occupancy.OCCUPIED)
    assert m.state_at([0.05, 3.05, -1.05]) == Occupancy.OCCUPIED


def test_live_write_binary_would_freeze_a_moved_obstacle():
    """Why snapshots copy the tree: writeBinary() snaps the live voxels to the clamps.

    A voxel saturated at the clamping maximum needs 9 misses; with a snapshot every 6
    frames (5 Hz at 30 Hz) the live tree is reset before it gets them, and never clears.
    """
    def clears(snapshot_live: bool) -> bool:
        m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
        person = Box.around((2.5, 0.0, -1.0), (0.5, 0.5, 1.8))
        for i in range(15):
            m.insert(frame(SENSOR, [WALL, FLOOR, person]), SENSOR, i / RATE_HZ)
        for i in range(15, 75):
            m.insert(frame(SENSOR, [WALL, FLOOR]), SENSOR, i / RATE_HZ)
            if i % 6 == 0:
                m.tree.writeBinary() if snapshot_live else m.snapshot(i / RATE_HZ)
        return len(m.occupied_centres([2.0, -0.5, -2.0], [2.9, 0.5, -0.1])) == 0

    assert clears(snapshot_live=False)
    assert not clears(snapshot_live=True)
