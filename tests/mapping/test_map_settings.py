"""MapSettings: defaults from the brief, derived clearing numbers, config bridge."""

from __future__ import annotations

import pytest

from avoidd.config import MapConfig
from avoidd.mapping.settings import MapSettings


def test_defaults_and_derived_clearing_numbers():
    s = MapSettings()
    assert (s.resolution_m, s.prob_hit, s.prob_miss) == (0.1, 0.7, 0.4)
    assert (s.clamping_min, s.clamping_max, s.max_range_m) == (0.12, 0.97, 5.0)
    assert s.window_m == (20.0, 20.0, 8.0) and s.dynamic_clear_s == 1.0
    # logit(0.97) = 3.48, logit(0.4) = -0.405: 9 misses; logit(0.12) = -1.99, logit(0.7) = 0.85.
    assert s.misses_to_clear == 9
    assert s.hits_to_occupy == 3
    assert s.min_rate_hz == pytest.approx(9.0)


def test_from_config_maps_every_key():
    cfg = MapConfig(resolution_m=0.2, window_x_m=30.0, window_y_m=24.0, window_z_m=6.0,
                    dynamic_clear_s=2.0)
    s = MapSettings.from_config(cfg)
    assert s.resolution_m == 0.2 and s.window_m == (30.0, 24.0, 6.0)
    assert s.dynamic_clear_s == 2.0 and s.clamping_max == cfg.clamping_max


@pytest.mark.parametrize("kwargs", [{"clamping_max": 0.4}, {"prob_miss": 0.6},
                                    {"resolution_m": 0.0}, {"window_m": (20.0, 0.0, 8.0)}])
def test_rejects_nonsense(kwargs):
    with pytest.raises(ValueError):
        MapSettings(**kwargs)
