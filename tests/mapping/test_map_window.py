"""Rolling window: a 500 m flight past walls keeps the map's size bounded."""

from __future__ import annotations

import time

import numpy as np
import pytest
import shipped_settings
from map_scenes import Box, frame

from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.occupancy import Occupancy
from avoidd.mapping.snapshot import octree_from_snapshot

ALT = -1.5
SIDE_WALLS = [Box(np.array([-10.0, -3.23, -4.0]), np.array([520.0, -3.03, 0.0])),
              Box(np.array([-10.0, 3.03, -4.0]), np.array([520.0, 3.23, 0.0])),
              Box(np.array([-10.0, -10.0, 0.03]), np.array([520.0, 10.0, 0.2]))]
PILLARS = [Box.around((x + 0.03, 1.5 if (x // 10) % 2 else -1.5, -2.0), (0.4, 0.4, 4.0))
           for x in range(10, 520, 10)]
STEP_M = 2.0


@pytest.fixture(scope="module")
def flight():
    m = LocalMap(shipped_settings.local_map(), center_world=np.array([0.0, 0.0, ALT]))
    log, behind = [], None
    for i, x in enumerate(np.arange(0.0, 500.0 + STEP_M / 2, STEP_M)):
        pos = np.array([x, 0.0, ALT])
        boxes = SIDE_WALLS + [p for p in PILLARS if abs(p.lo[0] - x) < 12]
        m.insert(frame(pos, boxes), pos, i / 30)
        m.recenter(pos)
        if i % 5 == 0:
            log.append((x, m.num_leaves, m.memory_bytes))
        if x == 494.0:  # what lies behind the camera now is never seen again
            behind = m.occupied_centres([490.5, -5.0, -5.0], [493.5, 5.0, 1.0])
    return m, np.array(log), behind


def test_leaves_and_memory_stay_bounded(flight):
    _, log, _ = flight
    x, leaves, mem = log.T
    plateau = slice(np.searchsorted(x, 30.0), np.searchsorted(x, 70.0))
    later = x > 60.0
    assert leaves[later].max() <= 1.3 * leaves[plateau].max()
    assert mem[later].max() <= 1.3 * mem[plateau].max()
    assert mem[-1] < 20e6


def test_nothing_far_from_the_vehicle_survives(flight):
    m, _, _ = flight
    here = np.array([500.0, 0.0, ALT])
    occ = m.occupied_centres()
    reach = np.asarray(m.settings.window_m) / 2 + 0.8 + 1.6
    assert len(occ) > 0
    assert np.all(np.abs(occ - here) <= reach)


def test_what_is_inside_the_window_is_kept(flight):
    m, _, behind = flight
    # The pillar at x = 490 was seen from 10 m back and is now 10 m behind, at the edge.
    assert m.state_of_box([490.03, 1.5, -1.5], [0.2, 0.2, 0.2]) == Occupancy.OCCUPIED
    assert len(behind) > 100
    assert np.all(m.tree.getLabels(behind) == Occupancy.OCCUPIED)


def test_snapshot_after_deletions_reads_back(flight):
    """Deleting whole cells leaves octomap's node counter too high; the snapshot's header
    must still carry the right count, or readBinary() fails."""
    m, _, _ = flight
    assert m.tree.size() > m.tree.calcNumNodes()
    s = m.snapshot(99.0)
    assert octree_from_snapshot(s).getNumLeafNodes() == s.num_leaves


def test_recenter_is_cheap_while_hovering():
    m = LocalMap(shipped_settings.local_map())
    m.insert(frame(np.array([0.0, 0.0, ALT]), SIDE_WALLS), np.array([0.0, 0.0, ALT]), 0.0)
    m.recenter(np.array([0.0, 0.0, ALT]))
    start = time.perf_counter()
    for i in range(1000):
        assert m.recenter(np.array([0.0005 * i, 0.0, ALT])) == 0
    assert (time.perf_counter() - start) / 1000 < 200e-6  # ~10 us; slack for loaded CI
    assert m.bbox == ((0.4995 - 10.0, -10.0, ALT - 4.0), (0.4995 + 10.0, 10.0, ALT + 4.0))
