"""Smoothing: shortcuts and corner cuts, never longer, every segment re-checked."""

from __future__ import annotations

import math

from planning_scenes import wall_with_gap, world_of

from avoidd.planning.smoothing import cut_corners, shortcut, smooth


def _length(points) -> float:
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def _outside_pillar(a, b) -> bool:
    """A check that forbids a 1 m pillar at (2, 0): segments sampled every 5 cm."""
    n = max(1, math.ceil(math.dist(a, b) / 0.05))
    for k in range(n + 1):
        x = a[0] + (b[0] - a[0]) * k / n
        y = a[1] + (b[1] - a[1]) * k / n
        if abs(x - 2.0) < 0.5 and abs(y) < 0.5:
            return False
    return True


ZIGZAG = [(0.0, 0.0, 0.0), (1.0, 1.0, 0.0), (2.0, 1.2, 0.0), (3.0, 1.0, 0.0), (3.5, 0.0, 0.0),
          (4.0, 0.0, 0.0)]


def test_shortcut_skips_what_it_can_see_past():
    assert shortcut(ZIGZAG, lambda a, b: True) == [ZIGZAG[0], ZIGZAG[-1]]
    cut = shortcut(ZIGZAG, _outside_pillar)
    assert cut[0] == ZIGZAG[0] and cut[-1] == ZIGZAG[-1] and len(cut) < len(ZIGZAG)
    assert all(_outside_pillar(a, b) for a, b in zip(cut, cut[1:]))


def test_corner_cutting_only_shortens_and_stays_valid():
    cut = cut_corners(ZIGZAG, _outside_pillar)
    assert cut[0] == ZIGZAG[0] and cut[-1] == ZIGZAG[-1]
    assert _length(cut) < _length(ZIGZAG)
    assert all(_outside_pillar(a, b) for a, b in zip(cut, cut[1:]))
    assert cut_corners(ZIGZAG, lambda a, b: False) == ZIGZAG  # nothing valid: unchanged


def test_smoothing_a_planner_like_path_in_a_map():
    world = world_of(wall_with_gap(), (0.0, 0.0, -1.5), (6.0, 0.0, -1.5))
    raw = [(0.0, 0.0, -1.5), (0.5, 1.0, -1.0), (1.5, 2.5, -1.6), (2.4, 2.4, -1.4),
           (3.1, 2.5, -1.5), (3.9, 2.6, -1.5), (4.5, 2.0, -1.8), (6.0, 0.0, -1.5)]
    assert world.path_valid(raw)
    smoothed = smooth(raw, world.motion_valid)
    assert world.path_valid(smoothed)
    assert _length(smoothed) < _length(raw)
    assert smoothed[0] == raw[0] and smoothed[-1] == raw[-1]
