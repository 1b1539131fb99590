"""GUIDED mode: take-off on command, then follow SET_POSITION_TARGET_LOCAL_NED setpoints.

A destination from the GCS (a MISSION_ITEM with current=2, MAV_CMD_DO_REPOSITION) is, as in
ArduPilot's ModeGuided::set_destination, a position target flown to in a straight line. Like
ModeGuided::get_wp, `reported_target` is the target while it is a position alone (a
destination, a position-only setpoint, the hold after a take-off), which POSITION_TARGET_
GLOBAL_INT reports; a target with a velocity is not reported.

As ArduPilot Copter: position targets are held forever; their velocity/acceleration
feed-forward moves the target along and stops after GUID_TIMEOUT without a new setpoint;
velocity and acceleration targets stop after GUID_TIMEOUT, then the vehicle holds where it
stops. A setpoint in an unsupported frame stops the vehicle. With simple avoidance on,
velocity targets are limited short of obstacles (avoidd.sim.proximity).
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from avoidd.mavlink.codec import mavlink
from avoidd.sim.flight_modes import HOLD_YAW, Behaviour, Step, hold_at, travel_yaw
from avoidd.sim.mode_vehicle import ModeVehicle
from avoidd.sim.position_control import ControlTarget
from avoidd.sim.setpoints import Setpoint, SetpointKind
from avoidd.sim.shaping import limit_ned
from avoidd.sim.yaw_control import YawTarget

TAKEOFF_DONE_M = 0.2


class Submode(Enum):
    IDLE = "idle"  # on the ground, waiting for MAV_CMD_NAV_TAKEOFF
    TAKEOFF = "takeoff"
    POSITION = "position"
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"
    HOLD = "hold"


class Guided(Behaviour):
    def __init__(self, ap: ModeVehicle) -> None:
        super().__init__(ap)
        self.submode = Submode.IDLE if ap.on_ground else Submode.HOLD
        self._pos = self._hold.copy()
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._yaw: YawTarget | None = None  # None: face the direction of travel
        self._last_setpoint_s = -math.inf
        self._position_only = False  # ArduPilot's SubMode::Pos (or WP): get_wp reports it

    @property
    def flying(self) -> bool:
        return self.submode is not Submode.IDLE

    def takeoff(self, ap: ModeVehicle, alt_down_m: float) -> None:
        """Climb straight up from the current position to NED down `alt_down_m`."""
        self._pos = np.array([ap.est_pos[0], ap.est_pos[1], alt_down_m])
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self.submode = Submode.TAKEOFF

    def shift(self, step_ned: np.ndarray) -> None:
        super().shift(step_ned)
        self._pos = self._pos + step_ned

    def destination(self, pos_ned: np.ndarray, t: float) -> None:
        """A position target with no velocity, flown to at WPNAV speed in a straight line."""
        self._pos = np.array(pos_ned, dtype=float)
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._last_setpoint_s = t
        self._position_only = True
        self.submode = Submode.POSITION

    @property
    def reported_target(self) -> np.ndarray | None:
        """What POSITION_TARGET_GLOBAL_INT reports (NED), or None: none is sent."""
        if self.submode is Submode.POSITION and self._position_only:
            return self._pos.copy()
        return None

    def set_yaw(self, target: YawTarget) -> None:
        self._yaw = target

    def setpoint(self, ap: ModeVehicle, sp: Setpoint, t: float) -> None:
        """Apply a decoded setpoint; callers only pass them while flying."""
        if sp.kind is SetpointKind.REJECTED:
            return
        if sp.kind is SetpointKind.BAD_FRAME:
            self._enter_hold(ap)
            return
        self._last_setpoint_s = t
        zero = np.zeros(3)
        self._vel = sp.vel_ned if sp.vel_ned is not None else zero
        self._acc = sp.acc_ned if sp.acc_ned is not None else zero
        self._position_only = sp.vel_ned is None and sp.acc_ned is None
        if sp.kind is SetpointKind.POSITION:
            self._pos = sp.pos_ned
            self.submode = Submode.POSITION
        elif sp.kind is SetpointKind.VELOCITY:
            self.submode = Submode.VELOCITY
        else:
            if self.submode is not Submode.ACCELERATION:
                self._vel = ap.controller.ref_vel.copy()
            self.submode = Submode.ACCELERATION
        if sp.yaw_rad is not None:
            self._yaw = YawTarget(yaw_rad=sp.yaw_rad)
        elif sp.yaw_rate_rad_s is not None:
            self._yaw = YawTarget(rate_rad_s=sp.yaw_rate_rad_s)
        else:
            self._yaw = None

    def step(self, ap: ModeVehicle, t: float, dt: float) -> Step:
        if ap.on_ground and self.submode is not Submode.TAKEOFF:
            self.submode = Submode.IDLE  # touched down: a new take-off command is needed
        if self.submode is Submode.IDLE:
            return None, HOLD_YAW
        timed_out = t - self._last_setpoint_s > ap.options.guid_timeout_s
        if timed_out and self._yaw is not None and self._yaw.rate_rad_s is not None:
            self._yaw = HOLD_YAW
        if self.submode is Submode.TAKEOFF:
            if abs(ap.est_pos[2] - self._pos[2]) < TAKEOFF_DONE_M:
                self.submode = Submode.POSITION
                self._position_only = True
            return hold_at(self._pos), HOLD_YAW if self._yaw is None else self._yaw
        if self.submode in (Submode.VELOCITY, Submode.ACCELERATION) and timed_out:
            self._enter_hold(ap)
        yaw = travel_yaw(ap) if self._yaw is None else self._yaw
        if self.submode is Submode.POSITION:
            if timed_out:
                self._vel = np.zeros(3)
                self._acc = np.zeros(3)
            self._pos = self._pos + self._vel * dt
            self._vel = self._vel + self._acc * dt
            return ControlTarget(pos_ned=self._pos.copy(), vel_ned=self._vel.copy(),
                                 acc_ned=self._acc.copy(), speed_xy_m_s=ap.speed_xy_m_s,
                                 avoid=ap.avoidance(t, position_target=True)), yaw
        if self.submode is Submode.VELOCITY:
            return ControlTarget(vel_ned=self._vel.copy(), acc_ned=self._acc.copy(),
                                 speed_xy_m_s=ap.speed_xy_m_s, avoid=ap.avoidance(t)), yaw
        if self.submode is Submode.ACCELERATION:
            lim = ap.limits
            self._vel = limit_ned(self._vel + self._acc * dt, ap.speed_xy_m_s,
                                  lim.speed_up_m_s, lim.speed_down_m_s)
            return ControlTarget(vel_ned=self._vel.copy(), acc_ned=self._acc.copy(),
                                 speed_xy_m_s=ap.speed_xy_m_s), yaw
        return hold_at(self._pos), yaw

    def _enter_hold(self, ap: ModeVehicle) -> None:
        self._position_only = False
        self._pos = ap.controller.stopping_point()
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self.submode = Submode.HOLD

    def landed_state(self, ap: ModeVehicle) -> int:
        if self.submode is Submode.TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        return super().landed_state(ap)
