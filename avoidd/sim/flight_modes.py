"""Navigation of the simple Copter modes: STABILIZE/ALT_HOLD, LOITER/BRAKE/POSHOLD, LAND, RTL.

Each mode is a Behaviour: every physics step it tells the controller what to follow (or None:
idle on the ground) and how to steer the heading. GUIDED and AUTO live in their own modules.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.mavlink.codec import mavlink
from avoidd.sim.mode_vehicle import ModeVehicle
from avoidd.sim.path import Leg
from avoidd.sim.position_control import ControlTarget
from avoidd.sim.yaw_control import YawTarget

Step = tuple[ControlTarget | None, YawTarget]
HOLD_YAW = YawTarget()
TRAVEL_YAW_MIN_SPEED_M_S = 1.0
WP_ACCEPT_M = 1.0
LANDED = mavlink.MAV_LANDED_STATE_ON_GROUND
IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR


def travel_yaw(ap: ModeVehicle) -> YawTarget:
    """Face the direction of travel when moving (WP_YAW_BEHAVIOR 2), else keep the heading."""
    vel = ap.controller.ref_vel
    if math.hypot(vel[0], vel[1]) < TRAVEL_YAW_MIN_SPEED_M_S:
        return HOLD_YAW
    return YawTarget(yaw_rad=math.atan2(vel[1], vel[0]))


def hold_at(point_ned: np.ndarray) -> ControlTarget:
    return ControlTarget(pos_ned=point_ned.copy())


class Behaviour:
    """Base: idle on the ground, hold position in the air."""

    disarm_on_touchdown = False

    def __init__(self, ap: ModeVehicle) -> None:
        self._hold = ap.controller.stopping_point()

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if ap.on_ground:
            return None, HOLD_YAW
        return hold_at(self._hold), HOLD_YAW

    def shift(self, step_ned: np.ndarray) -> None:
        """The estimate jumped by `step_ned` (an EKF reset): targets in it move with it."""
        self._hold = self._hold + step_ned

    def landed_state(self, ap: ModeVehicle) -> int:
        return LANDED if ap.on_ground else IN_AIR

    def on_touchdown(self, ap: ModeVehicle, t: float) -> None:
        """Called on the step the airframe touches the ground while armed."""


class Hold(Behaviour):
    """LOITER, BRAKE, POSHOLD with no pilot input: hold the point where the vehicle stops."""


class Stabilize(Behaviour):
    """STABILIZE / ALT_HOLD with no pilot input: level, hold altitude, drift with the wind."""

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if ap.on_ground:
            return None, HOLD_YAW
        return ControlTarget(pos_ned=np.array([np.nan, np.nan, self._hold[2]]),
                             hold_xy=False), HOLD_YAW


class Land(Behaviour):
    """Descend at land_speed_m_s over the current position; disarm at touchdown."""

    disarm_on_touchdown = True

    def __init__(self, ap: ModeVehicle, over_ned: np.ndarray | None = None) -> None:
        super().__init__(ap)
        if over_ned is not None:
            self._hold = over_ned.copy()

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if ap.on_ground:
            return None, HOLD_YAW
        target = ControlTarget(pos_ned=np.array([self._hold[0], self._hold[1], np.nan]),
                               vel_ned=np.array([0.0, 0.0, ap.options.land_speed_m_s]))
        return target, HOLD_YAW

    def landed_state(self, ap: ModeVehicle) -> int:
        return LANDED if ap.on_ground else mavlink.MAV_LANDED_STATE_LANDING


class ReturnToLaunch(Behaviour):
    """Climb to rtl_alt_m (if lower), fly home in a straight line, land there."""

    disarm_on_touchdown = True

    def __init__(self, ap: ModeVehicle) -> None:
        super().__init__(ap)
        start = ap.controller.stopping_point() if not ap.on_ground else ap.est_pos.copy()
        home = ap.home_ned
        alt_down = min(start[2], home[2] - ap.options.rtl_alt_m)
        climb_end = np.array([start[0], start[1], alt_down])
        self._return_end = np.array([home[0], home[1], alt_down])
        self._leg = Leg(start, climb_end, ap.limits, ap.speed_xy_m_s)
        self._phase = "climb"
        self._land: Land | None = None

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if self._land is not None:
            return self._land.step(ap, t, dt)
        if ap.on_ground and self._phase == "climb" and self._leg.length_m < 1e-3:
            return None, HOLD_YAW
        target = self._leg.step(ap.est_pos, dt)
        if self._leg.finished and np.linalg.norm(ap.est_pos - self._leg.end_ned) < WP_ACCEPT_M:
            if self._phase == "climb":
                self._phase = "return"
                self._leg = Leg(self._leg.end_ned, self._return_end, ap.limits,
                                ap.speed_xy_m_s)
            else:
                self._land = Land(ap, over_ned=self._return_end)
        return target, HOLD_YAW

    def landed_state(self, ap: ModeVehicle) -> int:
        if self._land is not None:
            return self._land.landed_state(ap)
        return super().landed_state(ap)
