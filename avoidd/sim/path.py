"""Straight-line legs: a target point that slides from start to end along the segment.

AUTO and RTL fly legs in straight lines (as a waypoint navigator does, wind or not): the
position controller is given a moving point on the segment with its velocity as
feed-forward, instead of the end point, which would let disturbances bend the path. The
point waits when the vehicle falls more than a leash behind it.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.sim.position_control import BRAKE_ACCEL_FRACTION, ControlTarget, Limits

LEASH_M = 4.0


class Leg:
    """One straight segment from `start_ned` to `end_ned` flown at most at `speed_xy_m_s`."""

    def __init__(self, start_ned: np.ndarray, end_ned: np.ndarray, limits: Limits,
                 speed_xy_m_s: float) -> None:
        self.start_ned = start_ned.copy()
        self.end_ned = end_ned.copy()
        delta = self.end_ned - self.start_ned
        self.length_m = float(np.linalg.norm(delta))
        self._dir = delta / self.length_m if self.length_m > 1e-6 else np.zeros(3)
        self._max_speed = _speed_along(self._dir, limits, speed_xy_m_s)
        self._accel = BRAKE_ACCEL_FRACTION * limits.accel_m_s2
        self._s_m = 0.0
        self._speed_m_s = 0.0
        self.speed_xy_m_s = speed_xy_m_s

    @property
    def finished(self) -> bool:
        """The sliding point has reached the end (the vehicle may still be converging)."""
        return self._s_m >= self.length_m - 1e-6

    def step(self, est_pos: np.ndarray, dt: float) -> ControlTarget:
        point = self.start_ned + self._dir * self._s_m
        behind = float(np.linalg.norm(point - est_pos))
        remaining = self.length_m - self._s_m
        goal = min(self._max_speed, math.sqrt(2.0 * self._accel * max(remaining, 0.0)))
        if behind > LEASH_M:
            goal = 0.0
        step = self._accel * dt
        before = self._speed_m_s
        self._speed_m_s = min(max(goal, before - step), before + step)
        self._s_m = min(self._s_m + self._speed_m_s * dt, self.length_m)
        if self.finished:
            self._speed_m_s = 0.0
        point = self.start_ned + self._dir * self._s_m
        accel = self._dir * ((self._speed_m_s - before) / dt)
        return ControlTarget(pos_ned=point, vel_ned=self._dir * self._speed_m_s,
                             acc_ned=accel, speed_xy_m_s=self.speed_xy_m_s)


def _speed_along(direction: np.ndarray, limits: Limits, speed_xy_m_s: float) -> float:
    """Largest speed along a unit `direction` that keeps within the xy and up/down limits."""
    best = math.inf
    horizontal = math.hypot(direction[0], direction[1])
    if horizontal > 1e-9:
        best = speed_xy_m_s / horizontal
    if direction[2] < -1e-9:
        best = min(best, limits.speed_up_m_s / -direction[2])
    elif direction[2] > 1e-9:
        best = min(best, limits.speed_down_m_s / direction[2])
    return 0.0 if math.isinf(best) else best
