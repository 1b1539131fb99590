"""The leash on wandering, row by row: when a leg has got no closer for too long, or has
flown far more than its straight length and got no closer lately, it gives up."""

from __future__ import annotations

import pytest

from avoidd.mission.leash import Progress

GOAL = (20.0, 0.0, -2.0)


def _walk(points: list[tuple[float, float]], dt_s: float = 1.0) -> Progress:
    """A leg from the origin toward GOAL through `points` (north, east), one a second."""
    p = Progress(straight_m=20.0, best_m=20.0, best_s=0.0, last=(0.0, 0.0, -2.0))
    for k, (n, e) in enumerate(points, start=1):
        p.update((n, e, -2.0), GOAL, k * dt_s)
    return p


@pytest.mark.parametrize("name, points, now, lost", [
    # Straight on: always progress.
    ("flying on", [(k, 0.0) for k in range(1, 19)], 18.0, False),
    # Hovering in place for 29 s: not yet; for 31 s: lost.
    ("hover 29 s", [(0.0, 0.0)] * 29, 29.0, False),
    ("hover 31 s", [(0.0, 0.0)] * 31, 31.0, True),
    # Sweeping along a wall 5 m out, to and fro: 80 m flown (4x the 20 m leg + 5 m) and
    # no closer for the last 5 s: lost before the 30 s are up.
    ("wall sweep", [(5.0, 0.0)] + [(5.0, (-8.0 if (k // 8) % 2 else 8.0) * ((k % 8) / 8))
                                   for k in range(1, 25)], 25.0, False),
    # A long way round that keeps getting closer is no wander, however far it goes.
    ("long way round", [(0.0, 3.0 * k) for k in range(1, 11)]
     + [(2.0 * k, 30.0) for k in range(1, 11)] + [(20.0, 30.0 - 3.0 * k) for k in range(1, 9)],
     28.0, False),
])
def test_when_a_leg_is_lost(name, points, now, lost):
    p = _walk(points)
    assert p.lost(now, max_detour=4.0, no_progress_s=30.0) is lost, name


def test_a_far_wander_is_lost_once_it_stops_getting_closer():
    # 5 m north, then 40 m east, back, and 20 m east again along a wall: 105 m on a 20 m leg.
    path = [(5.0, 0.0)] + [(5.0, float(e)) for e in list(range(1, 41))
                           + list(range(39, -1, -1)) + list(range(1, 21))]
    p = _walk(path, dt_s=0.25)
    assert p.flown_m > 4.0 * 20.0 + 5.0
    assert p.lost(len(path) * 0.25, max_detour=4.0, no_progress_s=30.0)
    assert not p.lost(len(path) * 0.25, max_detour=10.0, no_progress_s=30.0)


def test_time_held_back_by_slow_maps_is_not_time_without_progress():
    """A starved daemon crawls (the map cap): 40 s hovering that the maps held back do not
    count; the same 40 s free to fly do."""
    held = Progress(straight_m=20.0, best_m=20.0, best_s=0.0, last=(0.0, 0.0, -2.0))
    free = Progress(straight_m=20.0, best_m=20.0, best_s=0.0, last=(0.0, 0.0, -2.0))
    for k in range(1, 41):
        held.update((0.0, 0.0, -2.0), GOAL, float(k), counts=False)
        free.update((0.0, 0.0, -2.0), GOAL, float(k))
    assert not held.lost(40.0, max_detour=4.0, no_progress_s=30.0)
    assert free.lost(40.0, max_detour=4.0, no_progress_s=30.0)
    for k in range(41, 72):  # free to fly again, and still no closer
        held.update((0.0, 0.0, -2.0), GOAL, float(k))
    assert held.lost(71.0, max_detour=4.0, no_progress_s=30.0)
