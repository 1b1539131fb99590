"""The flown length the suite divides by the optimum: from the take-off top to the last
waypoint, as the optimum runs, so a take-off climb or a landing never counts as detour."""

from __future__ import annotations

import numpy as np
import pytest

from avoidd.sim.scenario import flown
from avoidd.sim.track import TrackSample

DT = 0.1
TOP = (0.0, 0.0, -2.0)
GOAL = (16.0, 0.0, -2.0)


def _track(points: list[tuple[float, float, float]], step_m: float = 0.05) -> list[TrackSample]:
    """The polyline sampled every `step_m`, armed throughout, landed at its two ends."""
    out = []
    t = 0.0
    for a, b in zip(points, points[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step_m)))
        for k in range(n):
            p = a + (b - a) * k / n
            out.append(TrackSample(t, *map(float, p), 0.0, 0.0, 0.0, 0.0, 3, True,
                                   bool(p[2] >= 0.0)))
            t += DT
    out.append(TrackSample(t, *map(float, points[-1]), 0.0, 0.0, 0.0, 0.0, 3, True, True))
    return out


def test_take_off_climb_and_landing_are_not_counted() -> None:
    track = _track([(0.0, 0.0, 0.0), TOP, GOAL, (16.0, 0.0, 0.0)])
    length, _ = flown(track, [TOP, GOAL])
    assert length == pytest.approx(16.0, abs=0.06)


def test_take_off_short_of_its_altitude_still_starts_at_the_top() -> None:
    # ArduPilot ends a take-off a little short; the leg then climbs the rest on its way.
    low = (0.0, 0.0, -1.8)
    track = _track([(0.0, 0.0, 0.0), low, GOAL, (16.0, 0.0, 0.0)])
    length, _ = flown(track, [TOP, GOAL])
    assert length == pytest.approx(0.2 + np.hypot(16.0, 0.2), abs=0.06)


def test_a_detour_counts_in_full() -> None:
    track = _track([(0.0, 0.0, 0.0), TOP, (8.0, 3.0, -2.0), GOAL, (16.0, 0.0, 0.0)])
    length, mission_s = flown(track, [TOP, GOAL])
    assert length == pytest.approx(2.0 * np.hypot(8.0, 3.0), abs=0.06)
    assert mission_s > 0.0


def test_a_track_that_never_arrives_ends_nearest_the_goal() -> None:
    track = _track([(0.0, 0.0, 0.0), TOP, (10.0, 0.0, -2.0)])
    length, _ = flown(track, [TOP, GOAL])
    assert length == pytest.approx(16.0, abs=0.06)  # 10 flown, 6 still to go
