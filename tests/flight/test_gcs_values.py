"""The GCS's view of avoidd in flight: NAMED_VALUE_FLOATs from component 196 at the
configured rate, with values that agree with what the flight did (avoidd.gcs_state)."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import pytest

from avoidd.config import default_config
from avoidd.gcs_state import CLEARANCE_REACH_M, PlannerState
from avoidd.sim.in_memory import make_flight
from avoidd.sim.scenario import Scenario, load_scenario, scenario_config, scenario_options

NAMES = ("AVD_CLEAR", "AVD_STATE", "AVD_SPDCAP", "AVD_CAPWHY", "AVD_MAPAGE")


def _fly(rate_hz: float):
    scenario = Scenario("single_obstacle", seed=0)
    config = scenario_config(scenario.mode, None)
    config = dataclasses.replace(config, gcs=dataclasses.replace(
        config.gcs, named_value_rate_hz=rate_hz))
    world, items = load_scenario(scenario, config)
    flight = make_flight(config=config, options=scenario_options(scenario, world.spec.home),
                         world=world)
    flight.upload(items)
    flight.start()
    flight.fly_to_end(120)
    return flight, config


@pytest.fixture(scope="module")
def flown():
    flight, config = _fly(2.0)
    series: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for t, component, name, value in flight.gcs.named_values:
        assert component == 196
        series[name].append((t, value))
    return flight, config, series


def test_every_value_comes_at_the_rate(flown):
    flight, _, series = flown
    assert set(series) == set(NAMES)
    for name in NAMES:
        times = [t for t, _ in series[name]]
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert len(times) > 20, name
        assert min(gaps) >= 0.5 - 0.011 and max(gaps) <= 0.5 + 0.011, (name, min(gaps),
                                                                        max(gaps))


def test_the_state_goes_through_the_flight_in_order(flown):
    _, _, series = flown
    states = [int(v) for _, v in series["AVD_STATE"]]
    seen = list(dict.fromkeys(states))
    assert PlannerState.TAKEOFF in seen and PlannerState.FLYING in seen
    assert seen.index(PlannerState.TAKEOFF) < seen.index(PlannerState.FLYING)
    assert states[0] == states[-1] == PlannerState.IDLE  # before, and after the landing
    assert PlannerState.HANDED_OVER in seen  # the landing is the autopilot's


def test_the_clearance_sees_the_obstacle_as_it_truly_is(flown):
    """Flying past the obstacle, the nearest mapped one comes within 2 m, and no nearer
    than the true world (floor included) allows, give or take a voxel and the noise."""
    flight, _, series = flown
    flying = [(t, v) for (t, v), (_, s) in zip(series["AVD_CLEAR"], series["AVD_STATE"])
              if s == PlannerState.FLYING]
    assert all(0.0 <= v <= CLEARANCE_REACH_M for _, v in flying)
    assert any(v == CLEARANCE_REACH_M for _, v in flying)  # nothing near, at times
    t_near, near = min(flying, key=lambda tv: tv[1])
    assert near < 2.0, near
    track = flight.sim.track
    sample = min(track, key=lambda s: abs(s.t_s - t_near))
    truth = flight.world.distance_to_surface(
        np.array([sample.north_m, sample.east_m, sample.down_m]), sample.t_s)[0]
    assert near >= truth - 0.25, (near, truth)


def test_the_speed_cap_and_the_map_age_are_sane_in_flight(flown):
    _, config, series = flown
    rows = zip(series["AVD_STATE"], series["AVD_SPDCAP"], series["AVD_CAPWHY"],
               series["AVD_MAPAGE"])
    flying = [(cap, why, age) for (_, s), (_, cap), (_, why), (_, age) in rows
              if s == PlannerState.FLYING]
    assert flying
    for cap, why, age in flying:
        assert 0.0 < cap <= config.guidance.cruise_speed_m_s + 1e-6
        assert why in (0, 1, 2, 3)
        assert 0.0 <= age <= config.safety.map_timeout_s  # older, and it would hold
    assert any(why == 0 and abs(cap - config.guidance.cruise_speed_m_s) < 1e-6
               for cap, why, _ in flying)  # mostly, the mission's own speed


@pytest.mark.parametrize(("rate_hz", "sends"), [(0.0, 0), (1.0, 6)])
def test_the_rate_is_the_configured_one(rate_hz, sends):
    config = default_config()
    config = dataclasses.replace(config, gcs=dataclasses.replace(
        config.gcs, named_value_rate_hz=rate_hz))
    flight = make_flight(config=config)  # blind, on the ground: values still go out
    flight.gcs.named_values.clear()
    flight.harness.run_for(6.0)
    got = len(flight.gcs.named_values)
    assert got % 5 == 0  # the five values go together
    # Six periods hold six sends, one more or less as the window falls on the periods.
    assert abs(got // 5 - sends) <= (1 if sends else 0), got
