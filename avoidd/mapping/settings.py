"""Parameters of the local occupancy map (the `map` section of config.yaml)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class MapSettings:
    """OctoMap sensor model, range and rolling window.

    Moving obstacles clear through OctoMap's own miss updates: a voxel saturated at
    `clamping_max` turns free after `misses_to_clear` frames whose rays cross it, so the
    sensor must run at `min_rate_hz` or faster for them to be gone within `dynamic_clear_s`.
    """

    resolution_m: float = 0.1
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamping_min: float = 0.12
    clamping_max: float = 0.97
    max_range_m: float = 5.0
    window_m: tuple[float, float, float] = (20.0, 20.0, 8.0)
    dynamic_clear_s: float = 1.0
    # Half extents of the box around the vehicle marked free on every frame: the vehicle is
    # there, so nothing else is (the thesis cleared such a box too). None: nothing marked.
    vehicle_clear_half_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.clamping_min < 0.5 < self.clamping_max < 1.0:
            raise ValueError("need 0 < clamping_min < 0.5 < clamping_max < 1")
        if not 0.5 < self.prob_hit < 1.0 or not 0.0 < self.prob_miss < 0.5:
            raise ValueError("need 0.5 < prob_hit < 1 and 0 < prob_miss < 0.5")
        if self.resolution_m <= 0 or self.max_range_m <= 0 or min(self.window_m) <= 0:
            raise ValueError("resolution, range and window must be positive")

    @classmethod
    def from_config(cls, cfg: Any) -> MapSettings:
        """From avoidd.config.MapConfig (duck-typed so the map does not import the config)."""
        return cls(resolution_m=cfg.resolution_m, prob_hit=cfg.prob_hit,
                   prob_miss=cfg.prob_miss, clamping_min=cfg.clamping_min,
                   clamping_max=cfg.clamping_max, max_range_m=cfg.max_range_m,
                   window_m=(cfg.window_x_m, cfg.window_y_m, cfg.window_z_m),
                   dynamic_clear_s=cfg.dynamic_clear_s)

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
