"""Position/velocity controller: a kinematically shaped reference, then a tracking loop.

The reference (position, velocity, acceleration) moves toward the target with the speed,
acceleration and jerk limits: desired velocity = feed-forward + square-root controller on the
reference's position error, and the reference acceleration reaches toward it at most at the
jerk limit. The airframe then tracks the reference with a cascaded P (position) / PI
(velocity) loop on the *estimated* state, so wind needs no model and GPS noise becomes wobble.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from avoidd.sim.dynamics import DRAG_PER_S
from avoidd.sim.shaping import limit_ned, limit_norm, sqrt_controller, sqrt_controller_vec

POS_GAIN = 1.0  # 1/s, square-root controller gain on reference position error
VEL_SHAPE_GAIN = 4.0  # 1/s, square-root controller gain on reference velocity error
# The position loop brakes on a fraction of max_accel: the rest is margin for the jerk limit,
# which delays braking; with the full value the reference would overshoot.
BRAKE_ACCEL_FRACTION = 0.5
# Tracking: position P feeding a velocity PI, as in a cascaded autopilot controller. The
# error dynamics s^3 + Kv s^2 + (Kv Kp + Ki) s + Ki Kp have roots -1.34 +/- 1.16j and -0.32.
TRACK_POS_GAIN = 1.0  # 1/s
TRACK_VEL_GAIN = 3.0  # 1/s
TRACK_VEL_INTEGRAL_GAIN = 1.0  # 1/s^2
INTEGRAL_LIMIT_M_S = 3.0
POS_ERROR_LEASH_M = 3.0


@dataclass(frozen=True)
class Limits:
    speed_xy_m_s: float
    speed_up_m_s: float
    speed_down_m_s: float
    accel_m_s2: float
    jerk_m_s3: float


@dataclass
class ControlTarget:
    """What to follow. NaN components of `pos_ned` are velocity-controlled axes.

    `hold_xy` False means no horizontal control (level attitude, drift with the wind).
    `avoid` limits the desired velocity, as simple avoidance does (avoidd.sim.proximity).
    """

    pos_ned: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    vel_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acc_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    speed_xy_m_s: float | None = None  # overrides Limits.speed_xy_m_s when set
    hold_xy: bool = True
    avoid: Callable[[np.ndarray], np.ndarray] | None = None


class PositionController:
    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.ref_pos = np.zeros(3)
        self.ref_vel = np.zeros(3)
        self.ref_acc = np.zeros(3)
        self._vel_integral = np.zeros(3)

    def reset(self, pos_ned: np.ndarray, vel_ned: np.ndarray) -> None:
        """Restart the reference at the measured state (on take-off, after landing)."""
        self.ref_pos = pos_ned.copy()
        self.ref_vel = vel_ned.copy()
        self.ref_acc = np.zeros(3)
        self._vel_integral = np.zeros(3)

    def shift(self, step_ned: np.ndarray) -> None:
        """The estimate jumped by `step_ned` (an EKF reset): move the reference with it, so
        the vehicle is not flown to undo a jump it never made."""
        self.ref_pos = self.ref_pos + step_ned

    def stopping_point(self) -> np.ndarray:
        """Where the reference comes to rest if it brakes now (hold point for LOITER/BRAKE)."""
        brake = BRAKE_ACCEL_FRACTION * self.limits.accel_m_s2
        speed = float(np.linalg.norm(self.ref_vel))
        if speed < 1e-6:
            return self.ref_pos.copy()
        return self.ref_pos + self.ref_vel * (speed / (2.0 * brake))

    def step(self, target: ControlTarget, est_pos: np.ndarray, est_vel: np.ndarray,
             dt: float, on_ground: bool) -> np.ndarray:
        """Advance the reference by `dt` and return the thrust acceleration NED (m/s^2)."""
        lim = self.limits
        speed_xy = lim.speed_xy_m_s if target.speed_xy_m_s is None else target.speed_xy_m_s
        if not target.hold_xy:
            self.ref_pos[:2] = est_pos[:2]
            self.ref_vel[:2] = est_vel[:2]
            self.ref_acc[:2] = 0.0
            self._vel_integral[:2] = 0.0
        desired_vel = self._desired_velocity(target, speed_xy)
        self._shape_reference(desired_vel, target.acc_ned, speed_xy, dt)
        if on_ground:
            # The ground stops the reference from going down, and nothing winds up meanwhile.
            self.ref_pos[2] = min(self.ref_pos[2], est_pos[2])
            self.ref_vel[2] = min(self.ref_vel[2], 0.0)
            self.ref_acc[2] = min(self.ref_acc[2], 0.0)
            self._vel_integral[:] = 0.0
        pos_err = self.ref_pos - est_pos
        pos_err[:2] = limit_norm(pos_err[:2], POS_ERROR_LEASH_M)
        pos_err[2] = min(max(pos_err[2], -POS_ERROR_LEASH_M), POS_ERROR_LEASH_M)
        vel_err = self.ref_vel + TRACK_POS_GAIN * pos_err - est_vel
        self._vel_integral = np.clip(self._vel_integral + vel_err * dt, -INTEGRAL_LIMIT_M_S,
                                     INTEGRAL_LIMIT_M_S)
        # The airframe's drag on its own velocity is known and fed forward; the wind is not,
        # and is left to the integrator, as it is on a real vehicle.
        thrust = (self.ref_acc + DRAG_PER_S * est_vel + TRACK_VEL_GAIN * vel_err
                  + TRACK_VEL_INTEGRAL_GAIN * self._vel_integral)
        if not target.hold_xy:
            thrust[:2] = 0.0
        return thrust

    def _desired_velocity(self, target: ControlTarget, speed_xy: float) -> np.ndarray:
        lim = self.limits
        brake = BRAKE_ACCEL_FRACTION * lim.accel_m_s2
        desired = target.vel_ned.copy()
        pos = target.pos_ned
        if not math.isnan(pos[0]) and not math.isnan(pos[1]):
            desired[:2] += sqrt_controller_vec(pos[:2] - self.ref_pos[:2], POS_GAIN, brake)
        if not math.isnan(pos[2]):
            desired[2] += sqrt_controller(pos[2] - self.ref_pos[2], POS_GAIN, brake)
        if target.avoid is not None:
            desired = target.avoid(desired)
        return limit_ned(desired, speed_xy, lim.speed_up_m_s, lim.speed_down_m_s)

    def _shape_reference(self, desired_vel: np.ndarray, acc_ff: np.ndarray, speed_xy: float,
                         dt: float) -> None:
        lim = self.limits
        goal_acc = acc_ff + sqrt_controller_vec(desired_vel - self.ref_vel, VEL_SHAPE_GAIN,
                                                lim.jerk_m_s3)
        goal_acc = limit_ned(goal_acc, lim.accel_m_s2, lim.accel_m_s2, lim.accel_m_s2)
        goal_acc = self._respect_speed_limits(goal_acc, speed_xy)
        self.ref_acc = self.ref_acc + limit_norm(goal_acc - self.ref_acc, lim.jerk_m_s3 * dt)
        self.ref_vel = self.ref_vel + self.ref_acc * dt
        self.ref_pos = self.ref_pos + self.ref_vel * dt

    def _respect_speed_limits(self, goal_acc: np.ndarray, speed_xy: float) -> np.ndarray:
        """Cap acceleration toward a speed limit so the jerk-limited reference stops at it.

        Feed-forward acceleration (a moving target) would otherwise carry the reference past
        the limit while its acceleration is ramped down at the jerk limit.
        """
        lim = self.limits
        out = goal_acc.copy()
        speed = float(np.linalg.norm(self.ref_vel[:2]))
        if speed > 1e-6:
            along = self.ref_vel[:2] / speed
            a_par = float(np.dot(out[:2], along))
            cap = math.sqrt(2.0 * lim.jerk_m_s3 * max(speed_xy - speed, 0.0))
            if a_par > cap:
                out[:2] -= along * (a_par - cap)
        up_room = lim.speed_up_m_s + min(self.ref_vel[2], 0.0)
        down_room = lim.speed_down_m_s - max(self.ref_vel[2], 0.0)
        if self.ref_vel[2] < 0.0:
            out[2] = max(out[2], -math.sqrt(2.0 * lim.jerk_m_s3 * max(up_room, 0.0)))
        elif self.ref_vel[2] > 0.0:
            out[2] = min(out[2], math.sqrt(2.0 * lim.jerk_m_s3 * max(down_room, 0.0)))
        return out
