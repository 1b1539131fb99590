"""Kinematic shaping helpers shared by the controllers: limits and the square-root controller.

The square-root controller is linear near zero error and follows the constant-deceleration
stopping curve far from it, so a target is approached as fast as the limit allows and without
overshoot (the idea behind ArduPilot's position controller; this is our own implementation).
"""

from __future__ import annotations

import math

import numpy as np


def sqrt_controller(error: float, gain: float, limit: float) -> float:
    """Rate that closes `error` with proportional `gain` and second-order `limit` (>0)."""
    linear_dist = limit / (gain * gain)
    if abs(error) <= linear_dist:
        return gain * error
    magnitude = math.sqrt(2.0 * limit * (abs(error) - 0.5 * linear_dist))
    return math.copysign(magnitude, error)


def sqrt_controller_vec(error: np.ndarray, gain: float, limit: float) -> np.ndarray:
    """The square-root controller applied along the direction of a vector error."""
    norm = float(np.linalg.norm(error))
    if norm < 1e-12:
        return np.zeros_like(error)
    return error * (sqrt_controller(norm, gain, limit) / norm)


def limit_norm(vec: np.ndarray, limit: float) -> np.ndarray:
    """`vec` scaled down, if needed, to length `limit`."""
    norm = float(np.linalg.norm(vec))
    if norm > limit > 0.0:
        return vec * (limit / norm)
    if limit <= 0.0:
        return np.zeros_like(vec)
    return vec


def limit_ned(vec: np.ndarray, xy_limit: float, up_limit: float, down_limit: float) -> np.ndarray:
    """A NED vector with its horizontal length and its up/down component limited."""
    out = np.empty(3)
    out[:2] = limit_norm(vec[:2], xy_limit)
    out[2] = min(max(vec[2], -up_limit), down_limit)
    return out


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
