"""True motion of the airframe: a point mass with thrust, drag against the air, and the ground.

The flat ground is at NED down = 0 (home altitude at start). Thrust is expressed as the
acceleration it produces net of gravity, so hovering is zero thrust acceleration; with the
motors off the airframe falls. Drag is linear in airspeed, which is what makes wind a
disturbance the controller must fight.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.sim.shaping import limit_norm, wrap_pi

GRAVITY_M_S2 = 9.80665
DRAG_PER_S = 0.25  # linear drag coefficient: 4 m/s of wind pushes with 1 m/s^2
MAX_LEAN_DEG = 30.0  # ANGLE_MAX: the horizontal thrust acceleration it allows
MAX_HORIZONTAL_THRUST_M_S2 = GRAVITY_M_S2 * math.tan(math.radians(MAX_LEAN_DEG))
MAX_CLIMB_THRUST_M_S2 = 0.8 * GRAVITY_M_S2  # thrust-to-weight 1.8
GROUND_DOWN_M = 0.0


class Airframe:
    """Ground-truth state; `step` integrates it with semi-implicit Euler."""

    def __init__(self) -> None:
        self.pos_ned = np.zeros(3)
        self.vel_ned = np.zeros(3)
        self.thrust_acc_ned = np.zeros(3)  # net of gravity, as last applied
        self.yaw_rad = 0.0
        self.yaw_rate_rad_s = 0.0
        self.on_ground = True

    def step(self, dt: float, thrust_acc_ned: np.ndarray | None, yaw_rate_rad_s: float,
             wind_ned: np.ndarray) -> None:
        """Advance `dt` seconds; `thrust_acc_ned` None means motors off (free fall)."""
        if thrust_acc_ned is None:
            thrust = np.array([0.0, 0.0, GRAVITY_M_S2])
            yaw_rate_rad_s = 0.0
        else:
            thrust = np.empty(3)
            thrust[:2] = limit_norm(thrust_acc_ned[:2], MAX_HORIZONTAL_THRUST_M_S2)
            thrust[2] = min(max(thrust_acc_ned[2], -MAX_CLIMB_THRUST_M_S2), GRAVITY_M_S2)
        self.thrust_acc_ned = thrust
        if self.on_ground and thrust[2] >= 0.0:
            # Resting on the ground: friction holds it, the air cannot move it.
            self.vel_ned[:] = 0.0
            self.pos_ned[2] = GROUND_DOWN_M
            self.yaw_rate_rad_s = 0.0 if thrust_acc_ned is None else yaw_rate_rad_s
            self.yaw_rad = wrap_pi(self.yaw_rad + self.yaw_rate_rad_s * dt)
            return
        acc = thrust + DRAG_PER_S * (wind_ned - self.vel_ned)
        self.vel_ned += acc * dt
        self.pos_ned += self.vel_ned * dt
        self.yaw_rate_rad_s = yaw_rate_rad_s
        self.yaw_rad = wrap_pi(self.yaw_rad + yaw_rate_rad_s * dt)
        self.on_ground = bool(self.pos_ned[2] >= GROUND_DOWN_M)
        if self.on_ground:
            self.pos_ned[2] = GROUND_DOWN_M
            self.vel_ned[:] = 0.0

    def attitude(self) -> tuple[float, float]:
        """Roll and pitch (rad) that tilt the thrust vector to give the horizontal thrust."""
        cos_y, sin_y = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_n, a_e = self.thrust_acc_ned[0], self.thrust_acc_ned[1]
        forward = a_n * cos_y + a_e * sin_y
        right = -a_n * sin_y + a_e * cos_y
        lift = GRAVITY_M_S2 - self.thrust_acc_ned[2]
        if self.on_ground or lift <= 0.0:
            return 0.0, 0.0
        return math.atan2(right, lift), math.atan2(-forward, lift)
