"""COMMAND_LONG / COMMAND_INT execution, returning the MAV_RESULT ArduPilot Copter would.

Both messages are read into one Command so each command is implemented once; in COMMAND_INT
param5/param6 arrive as x/y (degE7 for global frames) and param7 as z. The COMMAND_ACK is
sent by the caller, only to the link the command came from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from avoidd.geo import GeoPoint
from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.autopilot import FORCE_DISARM_MAGIC, Autopilot
from avoidd.sim.msgfactory import FACTORY as _F
from avoidd.sim.streams import StreamSchedule
from avoidd.sim.telemetry import Telemetry
from avoidd.sim.yaw_control import YawTarget

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
FAILED = mavlink.MAV_RESULT_FAILED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
C = mavlink
# Commands that ArduPilot Copter answers by switching mode.
MODE_COMMANDS = {
    C.MAV_CMD_NAV_LAND: CopterMode.LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH: CopterMode.RTL,
    C.MAV_CMD_NAV_LOITER_UNLIM: CopterMode.LOITER, C.MAV_CMD_MISSION_START: CopterMode.AUTO,
}


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]  # param1..param7
    is_int: bool = False  # COMMAND_INT: params[4:6] are x/y integers
    frame: int | None = None

    @classmethod
    def from_msg(cls, msg: MAVLinkMessage) -> Command:
        if msg.get_type() == "COMMAND_INT":
            return cls(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                                     float(msg.x), float(msg.y), msg.z), True, msg.frame)
        return cls(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                                 msg.param5, msg.param6, msg.param7))

    def latlon_deg(self) -> tuple[float, float]:
        x, y = self.params[4], self.params[5]
        return (x / 1e7, y / 1e7) if self.is_int else (x, y)


Reply = Callable[[MAVLinkMessage], None]


class CommandHandler:
    """Runs commands against the autopilot and a link's streams; `reply` sends on that link."""

    def __init__(self, ap: Autopilot, telemetry: Telemetry) -> None:
        self.ap = ap
        self.telemetry = telemetry
        self._table: dict[int, Callable[[Command, StreamSchedule, Reply, float], int]] = {
            C.MAV_CMD_DO_SET_MODE: self._set_mode,
            C.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            C.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            C.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            C.MAV_CMD_CONDITION_YAW: self._condition_yaw,
            C.MAV_CMD_DO_SET_HOME: self._set_home,
            C.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            C.MAV_CMD_DO_REPOSITION: self._reposition,
            C.MAV_CMD_GET_HOME_POSITION: self._get_home_position,
            C.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            C.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            C.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
        }

    def run(self, cmd: Command, streams: StreamSchedule, reply: Reply, now: float) -> int:
        if cmd.command in MODE_COMMANDS:
            return ACCEPTED if self.ap.set_mode(MODE_COMMANDS[cmd.command], now) else FAILED
        handler = self._table.get(cmd.command)
        if handler is None:
            return UNSUPPORTED
        # DO_REPOSITION's param4 (yaw) is NaN for "keep the heading", as MAVLink says.
        nan_ok = 4 if cmd.command != C.MAV_CMD_DO_REPOSITION else 3
        if not all(math.isfinite(p) for p in cmd.params[:nan_ok]):
            return FAILED
        return handler(cmd, streams, reply, now)

    def set_mode(self, base_mode: int, custom_mode: float, now: float) -> int:
        """Shared by MAV_CMD_DO_SET_MODE and the SET_MODE message."""
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FAILED  # ArduPilot only understands custom modes
        if not math.isfinite(custom_mode):
            return FAILED
        return ACCEPTED if self.ap.set_mode(int(custom_mode), now) else FAILED

    def _set_mode(self, cmd: Command, streams: StreamSchedule, reply: Reply, now: float) -> int:
        return self.set_mode(int(cmd.params[0]), cmd.params[1], now)

    def _arm_disarm(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                    now: float) -> int:
        if cmd.params[0] == 1.0:
            return ACCEPTED if self.ap.arm(now) else FAILED
        if cmd.params[0] == 0.0:
            forced = cmd.params[1] == FORCE_DISARM_MAGIC
            return ACCEPTED if self.ap.disarm(now, force=forced) else FAILED
        return UNSUPPORTED

    def _takeoff(self, cmd: Command, streams: StreamSchedule, reply: Reply, now: float) -> int:
        return ACCEPTED if self.ap.takeoff(cmd.params[6]) else FAILED

    def _change_speed(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                      now: float) -> int:
        return ACCEPTED if self.ap.set_speed_xy(cmd.params[1]) else FAILED

    def _condition_yaw(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                       now: float) -> int:
        angle_deg, _rate, direction, relative = cmd.params[:4]
        yaw = math.radians(angle_deg)
        if relative:
            yaw = self.ap.airframe.yaw_rad + (-yaw if direction < 0 else yaw)
        return ACCEPTED if self.ap.guided_yaw(YawTarget(yaw_rad=yaw)) else FAILED

    def _set_home(self, cmd: Command, streams: StreamSchedule, reply: Reply, now: float) -> int:
        if cmd.params[0] == 1.0:
            return ACCEPTED if self.ap.set_home(None) else FAILED
        lat, lon = cmd.latlon_deg()
        alt = cmd.params[6]
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
            return FAILED
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (lat == 0 and lon == 0):
            return FAILED
        return ACCEPTED if self.ap.set_home(GeoPoint(lat, lon, alt)) else FAILED

    def _reposition(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                    now: float) -> int:
        """MAV_CMD_DO_REPOSITION, as ArduPilot Copter's handle_command_int_do_reposition:
        outside GUIDED denied (the CHANGE_MODE flag is not modelled); a bad position denied;
        a destination GUIDED cannot take failed. A COMMAND_LONG is taken as a COMMAND_INT
        (GCS_MAVLINK::try_command_long_as_command_int), its altitude relative to home."""
        if self.ap.mode != CopterMode.GUIDED:
            return DENIED
        lat, lon = cmd.latlon_deg()
        alt = cmd.params[6]
        if not (math.isfinite(alt) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return DENIED
        frame = cmd.frame if cmd.is_int else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        if frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                         mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt += self.ap.home.alt_m
        elif frame not in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            return DENIED
        ok = self.ap.guided_destination(GeoPoint(lat, lon, alt), now)
        return ACCEPTED if ok else FAILED

    def _set_mission_current(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                             now: float) -> int:
        ok = self.ap.set_mission_current(int(cmd.params[0]), now)
        return ACCEPTED if ok else FAILED

    def _get_home_position(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                           now: float) -> int:
        msg = self.telemetry.home_position(now)
        if msg is None:
            return FAILED
        reply(msg)
        return ACCEPTED

    def _set_message_interval(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                              now: float) -> int:
        msg_id, interval_us = cmd.params[0], cmd.params[1]
        if not msg_id.is_integer() or msg_id < 0:
            return FAILED
        return ACCEPTED if streams.set_interval(int(msg_id), interval_us, now) else FAILED

    def _get_message_interval(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                              now: float) -> int:
        msg_id = int(cmd.params[0])
        reply(_F.message_interval_encode(msg_id, streams.interval_us(msg_id)))
        return ACCEPTED

    def _request_message(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                         now: float) -> int:
        msg = self.telemetry.build(int(cmd.params[0]), now)
        if msg is None:
            return FAILED
        reply(msg)
        return ACCEPTED

    def _request_capabilities(self, cmd: Command, streams: StreamSchedule, reply: Reply,
                              now: float) -> int:
        reply(self.telemetry.autopilot_version(now))
        return ACCEPTED
