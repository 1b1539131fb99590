"""Yaw arithmetic: headings wrap at +-pi, so every difference goes the short way round."""

from __future__ import annotations

import math

from avoidd.planning.base import NED

_MIN_HORIZONTAL = 0.1  # steeper than ~84 degrees the heading is noise: keep the yaw


def wrap(angle_rad: float) -> float:
    """The same angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def heading_of(direction_ned: NED) -> float | None:
    """Yaw that faces along `direction_ned`, or None when it is (nearly) vertical."""
    horizontal = math.hypot(direction_ned[0], direction_ned[1])
    if horizontal <= _MIN_HORIZONTAL * math.hypot(horizontal, direction_ned[2]):
        return None
    return math.atan2(direction_ned[1], direction_ned[0])


def turn_toward(yaw_rad: float, target_rad: float, max_step_rad: float) -> float:
    """`yaw_rad` turned the short way toward `target_rad` by at most `max_step_rad`."""
    error = wrap(target_rad - yaw_rad)
    return wrap(yaw_rad + min(max(error, -max_step_rad), max_step_rad))
