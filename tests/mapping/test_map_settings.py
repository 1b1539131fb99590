"""MapSettings: the shipped defaults, the derived clearing numbers, the map section."""

from __future__ import annotations

import math

import pytest
import shipped_settings

from avoidd.config import ConfigError, config_from_mapping
from avoidd.settings_from_config import map_settings


def test_defaults_and_derived_clearing_numbers():
    s = shipped_settings.local_map()
    assert (s.resolution_m, s.prob_hit, s.prob_miss) == (0.1, 0.7, 0.4)
    assert (s.clamping_min, s.clamping_max, s.max_range_m) == (0.12, 0.97, 5.0)
    assert s.window_m == (20.0, 20.0, 8.0) and s.dynamic_clear_s == 1.0
    # logit(0.97) = 3.48, logit(0.4) = -0.405: 9 misses; logit(0.12) = -1.99, logit(0.7) = 0.85.
    assert s.misses_to_clear == 9
    assert s.hits_to_occupy == 3
    assert s.min_rate_hz == pytest.approx(9.0)


def test_the_map_section_reaches_every_setting():
    config = config_from_mapping({"map": {"resolution_m": 0.2, "window_x_m": 30.0,
                                          "window_y_m": 24.0, "window_z_m": 6.0,
                                          "dynamic_clear_s": 2.0}})
    s = map_settings(config)
    assert s.resolution_m == 0.2 and s.window_m == (30.0, 24.0, 6.0)
    assert s.dynamic_clear_s == 2.0 and s.clamping_max == config.map.clamping_max


def test_the_vehicle_box_is_the_airframe_over_any_yaw_and_a_voxel_and_a_half():
    s = map_settings(config_from_mapping({}))
    r = math.hypot(0.3, 0.3) + 0.15  # the airframe: the 0.8 m box less its 0.1 m margin
    assert s.vehicle_clear_half_m == pytest.approx((r, r, 0.15 + 0.15))


@pytest.mark.parametrize("keys", [{"clamping_max": 0.4}, {"prob_miss": 0.6},
                                  {"resolution_m": 0.0}, {"window_y_m": 0.0}])
def test_the_config_refuses_nonsense(keys):
    with pytest.raises(ConfigError, match=f"map.{next(iter(keys))}"):
        config_from_mapping({"map": keys})
