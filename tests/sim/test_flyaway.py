"""The fly-away judge both suites share: distance from everything planned up to then."""

from __future__ import annotations

import pytest

from avoidd.config import default_config
from avoidd.sim.flyaway import max_deviation, stopping_m
from avoidd.sim.options import SimOptions

ROUTE = [(0.0, 0.0, -2.0), (10.0, 0.0, -2.0)]


def test_on_the_route_is_no_deviation_and_off_it_is_the_distance() -> None:
    along = [(t, (float(t), 0.0, -2.0), True) for t in range(11)]
    assert max_deviation(along, ROUTE, []) == pytest.approx(0.0)
    strayed = [*along, (11.0, (5.0, 3.0, -2.0), True)]
    assert max_deviation(strayed, ROUTE, []) == pytest.approx(3.0)
    on_ground = [(11.0, (5.0, 30.0, 0.0), False)]
    assert max_deviation(on_ground, ROUTE, []) == 0.0


def test_a_planned_path_counts_only_from_when_it_was_planned() -> None:
    detour = [(5.0, 0.0, -2.0), (5.0, 3.0, -2.0), (10.0, 0.0, -2.0)]
    sample = [(6.0, (5.0, 3.0, -2.0), True)]
    assert max_deviation(sample, ROUTE, [(5.5, detour, "blocked")]) == pytest.approx(0.0)
    assert max_deviation(sample, ROUTE, [(6.5, detour, "blocked")]) == pytest.approx(3.0)


def test_the_stopping_distance_grows_with_speed() -> None:
    config, options = default_config(), SimOptions(guid_timeout_s=0.5, max_accel_m_s2=3.0)
    assert stopping_m(0.0, config, options) == pytest.approx(config.guidance.max_lead_m)
    # 2 m/s: 1 m before GUID_TIMEOUT, then 4 / (2 * 1.5) m braking at half the limit.
    assert stopping_m(2.0, config, options) == \
        pytest.approx(1.0 + 4.0 / 3.0 + config.guidance.max_lead_m)
