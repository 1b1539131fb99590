"""Parameters of the local occupancy map: the `map` section of config.yaml, which declares
their defaults and ranges (avoidd.settings_from_config builds these)."""

from __future__ import annotations

import math
from dataclasses import dataclass


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class MapSettings:
    """OctoMap sensor model, range and rolling window.

    Moving obstacles clear through OctoMap's own miss updates: a voxel saturated at
    `clamping_max` turns free after `misses_to_clear` frames whose rays cross it, so the
    sensor must run at `min_rate_hz` or faster for them to be gone within `dynamic_clear_s`.
    """

    resolution_m: float
    prob_hit: float
    prob_miss: float
    clamping_min: float
    clamping_max: float
    max_range_m: float
    window_m: tuple[float, float, float]
    dynamic_clear_s: float
    # Half extents of the box around the vehicle marked free on every frame: the vehicle is
    # there, so nothing else is (the thesis cleared such a box too). None: nothing marked.
    vehicle_clear_half_m: tuple[float, float, float] | None

    @property
    def misses_to_clear(self) -> int:
        """Crossing frames that turn a saturated occupied voxel free (9 with the defaults)."""
        return math.floor(_logit(self.clamping_max) / -_logit(self.prob_miss)) + 1

    @property
    def hits_to_occupy(self) -> int:
        """Hits that turn a saturated free voxel occupied (3 with the defaults)."""
        return math.ceil(-_logit(self.clamping_min) / _logit(self.prob_hit))

    @property
    def min_rate_hz(self) -> float:
        """Sensor rate needed for moving obstacles to clear within `dynamic_clear_s`."""
        return self.misses_to_clear / self.dynamic_clear_s
