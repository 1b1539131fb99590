"""The flight core: modes, arming, take-off and landing, and one physics step of the vehicle.

It owns the true airframe, the wind, the position estimate and the controller, and runs the
current mode's Behaviour each step. It knows nothing of MAVLink links: commands arrive as
method calls, and what must be told to the world is collected in `events`.
"""

from __future__ import annotations

import math

import numpy as np

from avoidd.geo import GeoPoint, geo_to_ned, ned_to_geo
from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode, mode_name
from avoidd.sim.auto_mission import Auto
from avoidd.sim.dynamics import Airframe
from avoidd.sim.estimator import PositionEstimator
from avoidd.sim.events import Events
from avoidd.sim.flight_modes import Behaviour, Hold, Land, ReturnToLaunch, Stabilize
from avoidd.sim.guided import Guided
from avoidd.sim.mission_store import MissionStore
from avoidd.sim.options import SimOptions
from avoidd.sim.position_control import POS_GAIN, Limits, PositionController
from avoidd.sim.proximity import Proximity, VelocityLimit
from avoidd.sim.setpoints import decode_setpoint
from avoidd.sim.track import TrackSample
from avoidd.sim.wind import Wind
from avoidd.sim.yaw_control import YawTarget, yaw_rate_command

BEHAVIOURS = {
    CopterMode.STABILIZE: Stabilize, CopterMode.ALT_HOLD: Stabilize,
    CopterMode.GUIDED: Guided, CopterMode.LOITER: Hold, CopterMode.POSHOLD: Hold,
    CopterMode.BRAKE: Hold, CopterMode.LAND: Land, CopterMode.RTL: ReturnToLaunch,
}
SUPPORTED_MODES = set(BEHAVIOURS) | {CopterMode.AUTO}
ARMABLE_MODES = {CopterMode.STABILIZE, CopterMode.ALT_HOLD, CopterMode.GUIDED,
                 CopterMode.LOITER, CopterMode.POSHOLD}
FORCE_DISARM_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2 that disarms in flight


class Autopilot:
    """ArduPilot Copter's vehicle logic over a point-mass airframe, stepped in sim time."""

    def __init__(self, options: SimOptions, boot_s: float) -> None:
        self.options = options
        self.boot_s = boot_s
        seeds = np.random.SeedSequence(options.seed).spawn(2)
        self.airframe = Airframe()
        self.estimator = PositionEstimator(options.position_noise_m,
                                           np.random.default_rng(seeds[0]))
        self.wind = Wind(options.wind_speed_m_s, options.wind_from_deg, options.gust_m_s,
                         np.random.default_rng(seeds[1]))
        self.limits = _limits(options)
        self.controller = PositionController(self.limits)
        self.proximity = Proximity(options.avoid_margin_m, options.proximity_filter_hz,
                                   POS_GAIN, options.max_accel_m_s2)
        self.mission = MissionStore()
        self.events = Events()
        self.origin: GeoPoint = options.home
        self.home_ned = np.zeros(3)
        self.ekf_ready = False
        self.armed = False
        self.mode = CopterMode.STABILIZE
        self.speed_xy_m_s = options.max_speed_xy_m_s
        self.behaviour: Behaviour = Stabilize(self)
        self.t_s = boot_s
        self._landed_since_s: float | None = None

    # --- state, as the rest of the simulator reads it -------------------------------------
    @property
    def est_pos(self) -> np.ndarray:
        return self.estimator.pos_ned

    @property
    def est_vel(self) -> np.ndarray:
        return self.estimator.vel_ned

    @property
    def on_ground(self) -> bool:
        return self.airframe.on_ground

    @property
    def home(self) -> GeoPoint:
        return ned_to_geo(self.origin, *self.home_ned)

    @property
    def landed_state(self) -> int:
        """MAVLink: EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
        if not self.armed:
            if self.on_ground:
                return mavlink.MAV_LANDED_STATE_ON_GROUND
            return mavlink.MAV_LANDED_STATE_IN_AIR
        return self.behaviour.landed_state(self)

    def truth(self) -> TrackSample:
        a = self.airframe
        return TrackSample(
            t_s=self.t_s, north_m=float(a.pos_ned[0]), east_m=float(a.pos_ned[1]),
            down_m=float(a.pos_ned[2]), vn_m_s=float(a.vel_ned[0]),
            ve_m_s=float(a.vel_ned[1]), vd_m_s=float(a.vel_ned[2]), yaw_rad=a.yaw_rad,
            mode=int(self.mode), armed=self.armed, landed=a.on_ground,
        )

    # --- commands --------------------------------------------------------------------------
    def set_options(self, options: SimOptions) -> None:
        """New parameter values in flight (PARAM_SET): the limits and the avoidance margin
        follow at once; a leg already planned (AUTO, RTL) keeps the limits it began with."""
        self.options = options
        self.limits = _limits(options)
        self.controller.limits = self.limits
        self.proximity.margin_m = options.avoid_margin_m

    def set_mode(self, mode: int, t: float) -> bool:
        """Switch flight mode as ArduPilot would; a refusal is explained in a STATUSTEXT."""
        if mode not in SUPPORTED_MODES:
            self._mode_failed(mode, "unsupported mode")
            return False
        mode = CopterMode(mode)
        if mode == self.mode:
            return True
        if mode == CopterMode.AUTO:
            if self.mission.count <= 1 and self.armed:
                self._mode_failed(mode, "no mission")
                return False
            if self.armed and self.on_ground and not Auto.can_start_landed(self):
                self.events.text("Auto: Missing Takeoff Cmd", mavlink.MAV_SEVERITY_CRITICAL)
                self._mode_failed(mode, "init failed")
                return False
            self.behaviour = Auto(self, t)
        else:
            self.behaviour = BEHAVIOURS[mode](self)
        self.mode = mode
        return True

    def arm(self, t: float) -> bool:
        if self.armed:
            return True
        if not self.ekf_ready:
            self.events.text("PreArm: Need Position Estimate", mavlink.MAV_SEVERITY_CRITICAL)
            return False
        if self.mode not in ARMABLE_MODES:
            self.events.text("Arm: Mode not armable", mavlink.MAV_SEVERITY_CRITICAL)
            return False
        self.armed = True
        self._landed_since_s = t
        self._set_home_ned(np.array([self.est_pos[0], self.est_pos[1], self.airframe.pos_ned[2]]))
        self.behaviour = BEHAVIOURS[self.mode](self)
        return True

    def disarm(self, t: float, force: bool = False) -> bool:
        if not self.armed:
            return True
        if not self.on_ground and not force:
            self.events.text("Disarm: vehicle is flying", mavlink.MAV_SEVERITY_CRITICAL)
            return False
        self.armed = False
        self._landed_since_s = None
        return True

    def takeoff(self, alt_above_home_m: float) -> bool:
        """MAV_CMD_NAV_TAKEOFF: only in GUIDED, armed and on the ground."""
        if (self.mode != CopterMode.GUIDED or not self.armed or not self.on_ground
                or not math.isfinite(alt_above_home_m) or alt_above_home_m <= 0.0):
            return False
        if not isinstance(self.behaviour, Guided):
            return False
        self.behaviour.takeoff(self, self.home_ned[2] - alt_above_home_m)
        return True

    def guided_setpoint(self, msg: MAVLinkMessage, t: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: obeyed only in GUIDED while flying, else ignored."""
        if (self.mode != CopterMode.GUIDED or not self.armed or self.on_ground
                or not isinstance(self.behaviour, Guided) or not self.behaviour.flying):
            return
        sp = decode_setpoint(msg, self.est_pos, self.airframe.yaw_rad)
        self.behaviour.setpoint(self, sp, t)

    def guided_destination(self, point: GeoPoint, t: float) -> bool:
        """A destination from the GCS (MISSION_ITEM current=2, MAV_CMD_DO_REPOSITION): in
        GUIDED, armed and flying, a straight-line position target, as ArduPilot's
        ModeGuided::set_destination; refused otherwise."""
        if (self.mode != CopterMode.GUIDED or not self.armed or self.on_ground
                or not isinstance(self.behaviour, Guided) or not self.behaviour.flying
                or not self.ekf_ready):
            return False
        self.behaviour.destination(np.array(geo_to_ned(self.origin, point)), t)
        return True

    def guided_target(self) -> GeoPoint | None:
        """GUIDED's position target as POSITION_TARGET_GLOBAL_INT reports it, or None."""
        if self.mode != CopterMode.GUIDED or not isinstance(self.behaviour, Guided):
            return None
        target = self.behaviour.reported_target
        return None if target is None else ned_to_geo(self.origin, *target)

    def avoidance(self, t: float, position_target: bool = False) -> VelocityLimit | None:
        """Simple avoidance's velocity limit now, or None: disabled, no proximity data, or a
        position target (which ArduPilot does not limit, see avoidd.sim.proximity)."""
        if not self.options.avoid_enable or (position_target
                                             and not self.options.avoid_position_targets):
            return None
        return self.proximity.limiter(self.airframe.yaw_rad, t)

    def guided_yaw(self, target: YawTarget) -> bool:
        """MAV_CMD_CONDITION_YAW in GUIDED."""
        if self.mode != CopterMode.GUIDED or not isinstance(self.behaviour, Guided):
            return False
        self.behaviour.set_yaw(target)
        return True

    def set_speed_xy(self, speed_m_s: float) -> bool:
        if not math.isfinite(speed_m_s) or speed_m_s <= 0.0:
            return False
        self.speed_xy_m_s = speed_m_s
        return True

    def set_home(self, point: GeoPoint | None) -> bool:
        """MAV_CMD_DO_SET_HOME: `None` = the current position."""
        if not self.ekf_ready:
            return False
        if point is None:
            self._set_home_ned(np.array([self.est_pos[0], self.est_pos[1], self.est_pos[2]]))
        else:
            self._set_home_ned(np.array(geo_to_ned(self.origin, point)))
        return True

    def set_mission_current(self, seq: int, t: float) -> bool:
        if not 0 <= seq < self.mission.count:
            return False
        self.mission.current_seq = seq
        self.mission.complete = False
        self.events.mission_current_changed = True
        if self.mode == CopterMode.AUTO and self.armed and isinstance(self.behaviour, Auto):
            self.behaviour.jump_to(self, max(seq, 1), t)
        return True

    # --- simulation ------------------------------------------------------------------------
    def step(self, t: float, dt: float) -> None:
        """Advance one physics step ending at sim time `t`."""
        self.t_s = t
        af = self.airframe
        if not self.ekf_ready and t - self.boot_s >= self.options.ekf_ready_s:
            self._ekf_became_ready()
        wind = self.wind.step(dt)
        if not self.armed:
            self.controller.reset(self.est_pos, self.est_vel)
            af.step(dt, None, 0.0, wind)
            self.estimator.update(t, af.pos_ned, af.vel_ned)
            return
        reset = self.estimator.take_reset()
        if reset is not None:
            self.controller.shift(reset)
            self.behaviour.shift(reset)
        target, yaw_target = self.behaviour.step(self, t, dt)
        if target is None:
            self.controller.reset(self.est_pos, self.est_vel)
            thrust = np.zeros(3)
        else:
            thrust = self.controller.step(target, self.est_pos, self.est_vel, dt, af.on_ground)
        was_airborne = not af.on_ground
        af.step(dt, thrust, yaw_rate_command(yaw_target, af.yaw_rad), wind)
        # The estimate of the state at `t`: reported now, flown on during the next step.
        self.estimator.update(t, af.pos_ned, af.vel_ned)
        self._after_step(t, was_airborne)

    def _after_step(self, t: float, was_airborne: bool) -> None:
        if not self.on_ground:
            self._landed_since_s = None
            return
        landing = self.behaviour.disarm_on_touchdown
        if was_airborne:
            self.behaviour.on_touchdown(self, t)
        if self._landed_since_s is None:
            self._landed_since_s = t
        if landing:
            self.events.text("Land complete")
            self.disarm(t)
        elif (t - self._landed_since_s >= self.options.disarm_delay_s
              and self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND):
            self.events.text("Disarming motors")
            self.disarm(t)

    def _ekf_became_ready(self) -> None:
        self.ekf_ready = True
        self.events.origin_set = True
        self.events.text("EKF3 IMU0 origin set")
        self.events.text("EKF3 IMU0 is using GPS")
        self._set_home_ned(np.zeros(3))  # home == EKF origin == SimOptions.home at start

    def _set_home_ned(self, home_ned: np.ndarray) -> None:
        self.home_ned = home_ned
        self.events.home_changed = True

    def _mode_failed(self, mode: int, reason: str) -> None:
        self.events.text(f"Mode change to {mode_name(mode)} failed: {reason}",
                         mavlink.MAV_SEVERITY_WARNING)


def _limits(options: SimOptions) -> Limits:
    return Limits(options.max_speed_xy_m_s, options.max_speed_up_m_s,
                  options.max_speed_down_m_s, options.max_accel_m_s2, options.max_jerk_m_s3)
