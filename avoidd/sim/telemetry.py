"""MAVLink messages built from the flight core's state, as ArduPilot Copter fills them.

Builders return None when ArduPilot would not send the message yet (no EKF origin, no home).
Positions reported are the *estimate* (truth + GPS noise), as a real autopilot reports; only
SIM_STATE, ArduPilot SITL's message for its physics, carries the true state (a bench judges
flights by it, on SITL and here alike).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from avoidd.geo import ned_to_geo
from avoidd.geometry import rotation_from_euler
from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.sensing.quaternion import quaternion_from_rotation
from avoidd.sim.autopilot import Autopilot
from avoidd.sim.mission_store import MissionStore
from avoidd.sim.msgfactory import FACTORY as _F

# MAVLink: HEARTBEAT.base_mode. ArduPilot Copter sets GUIDED_ENABLED in these modes.
GUIDED_FLAG_MODES = {CopterMode.AUTO, CopterMode.GUIDED, CopterMode.LOITER, CopterMode.RTL,
                     CopterMode.CIRCLE, CopterMode.POSHOLD, CopterMode.BRAKE,
                     CopterMode.SMART_RTL}
ARDUCOPTER_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 255  # 4.5.7 official
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
S = mavlink
SENSORS = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | S.MAV_SYS_STATUS_SENSOR_3D_MAG | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
           | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_SENSOR_BATTERY)
NEEDS_POSITION = S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_AHRS
# No fence is configured; as ArduPilot, its health bit still reads "not breached" (GCSs such as
# MAVProxy announce "fence breach" otherwise).
HEALTHY_EXTRA = S.MAV_SYS_STATUS_GEOFENCE


class Telemetry:
    """Builds each supported message by id for the vehicle at sim time `now`."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        m = mavlink
        self._builders: dict[int, Callable[[float], MAVLinkMessage | None]] = {
            m.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            m.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            m.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            m.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            m.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            m.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            m.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self.gps_global_origin,
            m.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            m.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            m.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            m.MAVLINK_MSG_ID_SIM_STATE: self.sim_state,
            m.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: self.position_target_global_int,
        }

    @property
    def message_ids(self) -> set[int]:
        return set(self._builders)

    def build(self, msg_id: int, now: float) -> MAVLinkMessage | None:
        builder = self._builders.get(msg_id)
        return builder(now) if builder is not None else None

    def _boot_ms(self, now: float) -> int:
        return max(int(round((now - self.ap.boot_s) * 1000.0)), 0) & 0xFFFFFFFF

    def heartbeat(self, now: float) -> MAVLinkMessage:
        ap = self.ap
        base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if ap.mode in GUIDED_FLAG_MODES:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if ap.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY
        return _F.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                   base, int(ap.mode), status, 3)

    def sys_status(self, now: float) -> MAVLinkMessage:
        health = (SENSORS if self.ap.ekf_ready else SENSORS & ~NEEDS_POSITION) | HEALTHY_EXTRA
        return _F.sys_status_encode(SENSORS, SENSORS, health, 150, 12600, 500, 100,
                                    0, 0, 0, 0, 0, 0)

    def system_time(self, now: float) -> MAVLinkMessage:
        return _F.system_time_encode(0, self._boot_ms(now))

    def attitude(self, now: float) -> MAVLinkMessage:
        af = self.ap.airframe
        roll, pitch = af.attitude()
        return _F.attitude_encode(self._boot_ms(now), roll, pitch, af.yaw_rad, 0.0, 0.0,
                                  af.yaw_rate_rad_s)

    def local_position_ned(self, now: float) -> MAVLinkMessage | None:
        if not self.ap.ekf_ready:
            return None  # ArduPilot sends it only once the EKF has an origin
        p, v = self.ap.est_pos, self.ap.est_vel
        return _F.local_position_ned_encode(self._boot_ms(now), p[0], p[1], p[2], v[0], v[1], v[2])

    def sim_state(self, now: float) -> MAVLinkMessage:
        """The true state, as SITL's SIM_STATE: lat/lon in degrees (and degE7 in the int
        fields), NED velocity; never streamed unless asked (SET_MESSAGE_INTERVAL)."""
        af = self.ap.airframe
        roll, pitch = af.attitude()
        here = ned_to_geo(self.ap.origin, *af.pos_ned)
        q = quaternion_from_rotation(rotation_from_euler(roll, pitch, af.yaw_rad))
        v = af.vel_ned
        return _F.sim_state_encode(
            *map(float, q), roll, pitch, af.yaw_rad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            here.lat_deg, here.lon_deg, here.alt_m, 0.0, 0.0, float(v[0]), float(v[1]),
            float(v[2]), _deg_e7(here.lat_deg), _deg_e7(here.lon_deg))

    def position_target_global_int(self, now: float) -> MAVLinkMessage | None:
        """GUIDED's position target, as ArduPilot Copter's send_position_target_global_int:
        only while get_wp has one, in MAV_FRAME_GLOBAL (AMSL), every field but the
        position ignored (0xFFF8)."""
        target = self.ap.guided_target()
        if target is None or not self.ap.ekf_ready:
            return None
        return _F.position_target_global_int_encode(
            self._boot_ms(now), mavlink.MAV_FRAME_GLOBAL, 0xFFF8, _deg_e7(target.lat_deg),
            _deg_e7(target.lon_deg), target.alt_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def global_position_int(self, now: float) -> MAVLinkMessage:
        ap = self.ap
        p, v = ap.est_pos, ap.est_vel
        here = ned_to_geo(ap.origin, p[0], p[1], p[2])
        # MAVLink: GLOBAL_POSITION_INT lat/lon degE7, alt/relative_alt mm, vx/vy/vz cm/s, hdg cdeg
        hdg = int(round(math.degrees(ap.airframe.yaw_rad) * 100.0)) % 36000
        return _F.global_position_int_encode(
            self._boot_ms(now), _deg_e7(here.lat_deg), _deg_e7(here.lon_deg),
            int(round(here.alt_m * 1000.0)), int(round((ap.home_ned[2] - p[2]) * 1000.0)),
            _cm_s(v[0]), _cm_s(v[1]), _cm_s(v[2]), hdg)

    def mission_current(self, now: float) -> MAVLinkMessage:
        return mission_current_message(self.ap.mission, self.ap.mode == CopterMode.AUTO)

    def gps_global_origin(self, now: float) -> MAVLinkMessage | None:
        if not self.ap.ekf_ready:
            return None
        o = self.ap.origin
        return _F.gps_global_origin_encode(_deg_e7(o.lat_deg), _deg_e7(o.lon_deg),
                                           int(round(o.alt_m * 1000.0)), _usec(now))

    def home_position(self, now: float) -> MAVLinkMessage | None:
        ap = self.ap
        if not ap.ekf_ready:
            return None  # home is not set before the EKF has a position
        h, hn = ap.home, ap.home_ned
        return _F.home_position_encode(_deg_e7(h.lat_deg), _deg_e7(h.lon_deg),
                                       int(round(h.alt_m * 1000.0)), hn[0], hn[1], hn[2],
                                       [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, _usec(now))

    def extended_sys_state(self, now: float) -> MAVLinkMessage:
        return _F.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                            self.ap.landed_state)

    def autopilot_version(self, now: float) -> MAVLinkMessage:
        return _F.autopilot_version_encode(CAPABILITIES, ARDUCOPTER_VERSION, 0, 0, 0,
                                           [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


def mission_current_message(store: MissionStore, in_auto: bool) -> MAVLinkMessage:
    """MAVLink: MISSION_CURRENT.total excludes home ("on last item, sequence == total")."""
    total = max(store.count - 1, 0)
    if total == 0:
        state = mavlink.MISSION_STATE_NO_MISSION
    elif store.complete:
        state = mavlink.MISSION_STATE_COMPLETE
    elif not store.started:
        state = mavlink.MISSION_STATE_NOT_STARTED
    else:
        state = mavlink.MISSION_STATE_ACTIVE if in_auto else mavlink.MISSION_STATE_PAUSED
    return _F.mission_current_encode(store.current_seq, total, state, 1 if in_auto else 2)


def statustext(severity: int, text: str) -> MAVLinkMessage:
    return _F.statustext_encode(severity, text.encode()[:50])


def _deg_e7(deg: float) -> int:
    return int(round(deg * 1e7))


def _cm_s(v_m_s: float) -> int:
    return max(min(int(round(v_m_s * 100.0)), 32767), -32768)


def _usec(now: float) -> int:
    return max(int(now * 1e6), 0)
