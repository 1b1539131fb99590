"""Air movement over the field: a steady wind plus random gusts, in NED metres per second."""

from __future__ import annotations

import math

import numpy as np

# Gusts are a first-order Gauss-Markov (Ornstein-Uhlenbeck) process with this correlation time,
# so they come and go over a few seconds instead of jittering at the physics rate.
GUST_TIME_CONSTANT_S = 2.0


class Wind:
    """Wind velocity; `wind_from_deg` is meteorological (the direction the air comes from)."""

    def __init__(self, speed_m_s: float, from_deg: float, gust_m_s: float,
                 rng: np.random.Generator) -> None:
        to_rad = math.radians(from_deg + 180.0)
        self.steady_ned = np.array([speed_m_s * math.cos(to_rad), speed_m_s * math.sin(to_rad),
                                    0.0])
        self.gust_std_m_s = gust_m_s
        self._rng = rng
        self._gust = np.zeros(3)

    def step(self, dt: float) -> np.ndarray:
        """Advance the gust process by `dt` seconds; return the air velocity NED (m/s)."""
        if self.gust_std_m_s > 0.0:
            decay = math.exp(-dt / GUST_TIME_CONSTANT_S)
            # Exact discretisation keeps the stationary std at gust_std_m_s for any dt.
            drive = self.gust_std_m_s * math.sqrt(1.0 - decay * decay)
            self._gust[:2] = decay * self._gust[:2] + drive * self._rng.standard_normal(2)
        return self.steady_ned + self._gust
