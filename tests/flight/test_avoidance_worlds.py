"""Avoidance end to end through the shipped worlds, in memory: the simulated D435, the real
perception pipeline, the OMPL planner and the guidance fly each world's mission as the
scenario suite does, judged against the true geometry (never the map). The events that
force a replan are in test_avoidance_events.py (a second file, so CI's two workers share
the flights)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from avoidd.config import default_config
from avoidd.sim.assessment import airborne
from avoidd.sim.scenario import WORLDS, Scenario, run_scenario

MARGIN_M = default_config().planning.margin_m


@functools.cache
def _suite_run(world: str, seed: int):
    """A scenario-suite run, flown once per test session however many tests judge it."""
    return run_scenario(Scenario(world, seed=seed))


@pytest.mark.parametrize("world", WORLDS)
def test_each_shipped_world_flies_without_collision_keeping_the_margin(world: str) -> None:
    result = _suite_run(world, 0)
    assert result.finished, (result.error, result.texts)
    assert not result.collided
    assert result.min_clearance_m >= MARGIN_M, (result.min_clearance_m, result.texts)
    assert result.path_ratio < 2.5, result.path_ratio  # no wandering off (the corridor: ~1.7)


def test_the_walking_people_never_touch_the_drone_on_other_seeds() -> None:
    result = _suite_run("walking_people", 1)
    assert result.finished and not result.collided, result.texts
    assert result.min_clearance_m >= MARGIN_M


def test_yaw_follows_the_direction_of_travel() -> None:
    # The camera looks where the vehicle goes: its yaw leads the turns along the path (it
    # looks 1 m ahead), so it is judged against where the vehicle is half a second later.
    result = _suite_run("dense_field", 0)
    track = airborne(result.track)
    step = round(0.5 / (track[1].t_s - track[0].t_s))
    errors = [abs(math.remainder(s.yaw_rad - math.atan2(later.east_m - s.east_m,
                                                        later.north_m - s.north_m), math.tau))
              for s, later in zip(track, track[step:]) if math.hypot(s.vn_m_s, s.ve_m_s) > 1.0]
    assert len(errors) > 50
    assert np.percentile(np.degrees(errors), 90) < 20.0
    assert np.degrees(max(errors)) < 45.0  # never sideways
