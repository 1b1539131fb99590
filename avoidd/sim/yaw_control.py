"""Heading control: turn toward a yaw target, or at a commanded rate, at a limited yaw rate."""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.sim.shaping import sqrt_controller, wrap_pi

MAX_YAW_RATE_RAD_S = math.radians(90.0)
YAW_ACCEL_RAD_S2 = math.radians(180.0)
YAW_GAIN = 3.0


@dataclass(frozen=True)
class YawTarget:
    """Exactly one of `yaw_rad` (absolute heading, NED) or `rate_rad_s`; neither = hold."""

    yaw_rad: float | None = None
    rate_rad_s: float | None = None


def yaw_rate_command(target: YawTarget, yaw_rad: float) -> float:
    """Yaw rate (rad/s) to apply now for `target` at current heading `yaw_rad`."""
    if target.yaw_rad is not None:
        rate = sqrt_controller(wrap_pi(target.yaw_rad - yaw_rad), YAW_GAIN, YAW_ACCEL_RAD_S2)
    elif target.rate_rad_s is not None:
        rate = target.rate_rad_s
    else:
        rate = 0.0
    return min(max(rate, -MAX_YAW_RATE_RAD_S), MAX_YAW_RATE_RAD_S)
