"""How noisy the position estimate is, measured from the estimates themselves.

The box facing its way leaves `margin_m` beside the airframe; a position estimate that is
off by more than that puts the real airframe where the planner never checked. The reported
velocity is smooth where the position is not (Doppler), so a reference dead-reckoned from it
and pulled slowly toward the position follows the vehicle, not the noise: the position's
distance from it is the noise, whose horizontal spread is averaged here.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PoseNoise"]

_PULL_S = 1.0  # the reference follows the position with this time constant
_AVERAGE_S = 2.0  # the spread is averaged over about this long
_MAX_GAP_S = 0.5  # a longer gap re-anchors the reference (velocity proves little then)


class PoseNoise:
    """Fed every position estimate (seconds, NED metres, NED m/s); `std_m` is the horizontal
    noise's standard deviation per axis, 0 until measured."""

    def __init__(self) -> None:
        self._t_s: float | None = None
        self._ref = np.zeros(3)
        self._vel = np.zeros(3)
        self._var = 0.0

    @property
    def std_m(self) -> float:
        return math.sqrt(self._var)

    def update(self, t_s: float, position_ned, velocity_ned) -> None:
        pos = np.asarray(position_ned, float)
        vel = np.asarray(velocity_ned, float)
        if not (np.isfinite(pos).all() and np.isfinite(vel).all() and math.isfinite(t_s)):
            return
        dt = None if self._t_s is None else t_s - self._t_s
        if dt is not None and dt <= 0.0:
            return
        self._t_s = t_s
        if dt is None or dt > _MAX_GAP_S:
            self._ref, self._vel = pos.copy(), vel
            return
        self._ref = self._ref + 0.5 * (self._vel + vel) * dt
        self._vel = vel
        off = pos - self._ref
        self._ref = self._ref + off * min(1.0, dt / _PULL_S)
        spread = 0.5 * float(off[0] ** 2 + off[1] ** 2)
        self._var += (spread - self._var) * min(1.0, dt / _AVERAGE_S)
