"""SimVehicle: the simulated ArduPilot Copter as a sans-I/O MAVLink endpoint.

No sockets and no clock: links are integer channels, bytes go in with `receive` and out with
`drain`, and sim time `now` (seconds) is passed into every call. `update(now)` advances the
physics in fixed steps and queues the streams that are due. An asyncio adapter (server.py)
or a test pumps the bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from avoidd.geo import GeoPoint
from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim import params
from avoidd.sim.autopilot import Autopilot
from avoidd.sim.commands import Command, CommandHandler
from avoidd.sim.mission_server import MissionServer
from avoidd.sim.msgfactory import FACTORY as _F
from avoidd.sim.options import SimOptions, SimOptionsError
from avoidd.sim.routing import route
from avoidd.sim.streams import DEFAULT_INTERVALS_S, ON_REQUEST_INTERVALS_S, StreamSchedule
from avoidd.sim.telemetry import Telemetry, statustext
from avoidd.sim.track import TrackSample

SYSTEM_ID = 1
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
NO_PARAM_INDEX = 65535  # PARAM_VALUE.param_index (uint16) for -1: a value not from a list
MAX_QUEUED_BYTES = 256 * 1024  # like a full UART buffer: beyond this, output is dropped


@dataclass
class _Channel:
    codec: Codec  # this link's parser state and outgoing sequence numbers
    streams: StreamSchedule
    out: bytearray


class SimVehicle:
    """An ArduPilot-Copter-like vehicle, system 1 component 1, speaking MAVLink 2."""

    def __init__(self, options: SimOptions, now: float = 0.0) -> None:
        self.options = options
        self._ap = Autopilot(options, now)
        self._telemetry = Telemetry(self._ap)
        self._commands = CommandHandler(self._ap, self._telemetry)
        self._missions = MissionServer(self._ap.mission, self._send, self._home_item,
                                       self._ap.set_mission_current, self._guided_item)
        self._channels: dict[int, _Channel] = {}
        self._unasked = ON_REQUEST_INTERVALS_S if options.streams_on_request else \
            DEFAULT_INTERVALS_S
        self._next_channel = 1
        self._boot_s = now
        self._dt = 1.0 / options.physics_rate_hz
        self._track_period_s = 1.0 / options.track_rate_hz
        self._steps = 0
        self._next_track_s = now
        self.track: list[TrackSample] = []
        self.setpoints_received: list[tuple[float, int]] = []
        self.statustexts_seen: list[tuple[float, int, int, str]] = []
        self._record_track()

    # --- links ----------------------------------------------------------------------------
    def open_channel(self) -> int:
        """A new link (TCP client, UDP peer, in-memory peer); streams start on it at once."""
        channel = self._next_channel
        self._next_channel += 1
        codec = Codec(SYSTEM_ID, COMPONENT_ID)
        if self.options.signing_key is not None:
            # Like an ArduPilot without GPS time: the timestamp starts low and catches up
            # with the first signed frame received (link id = channel, as ArduPilot's).
            codec.enable_signing(self.options.signing_key, link_id=channel % 256, timestamp=0,
                                 accept_unsigned=False)
        self._channels[channel] = _Channel(
            codec, StreamSchedule(self._ap.t_s, self._telemetry.message_ids, self._unasked),
            bytearray())
        return channel

    def rejected_frames(self, channel: int) -> int:
        """Frames dropped on `channel` for a missing or wrong signature."""
        return self._channels[channel].codec.rejected_frames

    def close_channel(self, channel: int) -> None:
        self._channels.pop(channel, None)
        self._missions.close_channel(channel)

    def drain(self, channel: int) -> bytes:
        """Bytes to send on `channel` since the last drain."""
        ch = self._channels[channel]
        data = bytes(ch.out)
        ch.out.clear()
        return data

    # --- time and input -------------------------------------------------------------------
    def update(self, now: float) -> None:
        """Advance physics to `now` in fixed steps and queue the stream messages due."""
        self._advance(now)
        self._missions.update(now)
        for channel, ch in self._channels.items():
            for msg_id in ch.streams.due(now):
                msg = self._telemetry.build(msg_id, now)
                if msg is not None:
                    self._send(channel, msg)

    def receive(self, channel: int, data: bytes, now: float) -> None:
        """Raw MAVLink bytes that arrived on `channel` at `now` (physics first catches up)."""
        ch = self._channels[channel]
        self._advance(now)
        for msg in ch.codec.decode(data):
            r = route(msg, SYSTEM_ID, COMPONENT_ID)
            if r.forward:
                raw = msg.get_msgbuf()
                for other, och in self._channels.items():
                    if other != channel:
                        _append(och, bytes(raw))
            self._observe(msg, now)
            if r.handle:
                self._handle(channel, msg, now)
        self._flush_events(now)

    # --- state for tests and tools -------------------------------------------------------
    @property
    def truth(self) -> TrackSample:
        return replace(self._ap.truth(), setpoints_received=len(self.setpoints_received))

    @property
    def mission(self) -> list[MissionItem]:
        """The stored mission as a download returns it: item 0 is the current home."""
        return self._missions.items()

    @property
    def autopilot(self) -> Autopilot:
        """The flight core, for diagnostics (estimate vs truth, mode internals)."""
        return self._ap

    # --- internals ------------------------------------------------------------------------
    def _advance(self, now: float) -> None:
        while self._boot_s + (self._steps + 1) * self._dt <= now + 1e-9:
            self._steps += 1
            t = self._boot_s + self._steps * self._dt
            self._ap.step(t, self._dt)
            if t + 1e-9 >= self._next_track_s:
                self._record_track()
        self._flush_events(now)

    def _record_track(self) -> None:
        self.track.append(self.truth)
        self._next_track_s += self._track_period_s

    def _observe(self, msg: MAVLinkMessage, now: float) -> None:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.statustexts_seen.append((now, msg.get_srcSystem(), msg.get_srcComponent(),
                                          msg.text))
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoints_received.append((now, msg.type_mask))

    def _handle(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._ap.guided_setpoint(msg, now)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._run_command(channel, msg, now)
        elif kind == "SET_MODE":
            result = self._commands.set_mode(msg.base_mode, msg.custom_mode, now)
            # ArduPilot acks SET_MODE with COMMAND_ACK whose command is the message id (11).
            self._ack(channel, msg, mavlink.MAVLINK_MSG_ID_SET_MODE, result)
        elif kind == "OBSTACLE_DISTANCE":
            self._ap.proximity.handle(msg, now)
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(channel, msg)
        elif kind == "PARAM_REQUEST_LIST":
            self._param_list(channel)
        elif kind == "PARAM_SET":
            self._param_set(channel, msg)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # MAVLink: a request; the reply carries our clock in tc1 (ns)
                tc1 = int(round((now - self._boot_s) * 1e9))
                self._send(channel, _F.timesync_encode(tc1, msg.ts1))
        else:
            self._missions.handle(channel, msg, now)

    def _param_read(self, channel: int, msg: MAVLinkMessage) -> None:
        """PARAM_REQUEST_READ by name or index; like ArduPilot, no answer for a name or an
        index it does not have."""
        if msg.param_index >= 0:
            if msg.param_index >= len(params.PARAMS):
                return
            name = params.PARAMS[msg.param_index].name
        else:
            name = str(msg.param_id).rstrip("\x00")
        index = params.index_of(name)
        if index is not None:
            self._send(channel, self._param_msg(name, index))

    def _param_list(self, channel: int) -> None:
        for index, p in enumerate(params.PARAMS):
            self._send(channel, self._param_msg(p.name, index))

    def _param_set(self, channel: int, msg: MAVLinkMessage) -> None:
        """PARAM_SET as ArduPilot takes it: an unknown name or a value that is not finite is
        ignored; a stored value is announced on every link (index -1, as AP_Param's save
        does); a refused one gets "Param write denied" and its old value, on this link."""
        name = str(msg.param_id).rstrip("\x00")
        if params.index_of(name) is None or not math.isfinite(msg.param_value):
            return
        try:
            options = params.with_value(self.options, name, msg.param_value)
        except SimOptionsError:
            # ArduPilot's text, with the value refused (the options' reason is too long for
            # a STATUSTEXT's 50 characters).
            self._send(channel, statustext(mavlink.MAV_SEVERITY_WARNING,
                                           f"Param write denied ({name} {msg.param_value:g})"))
            self._send(channel, self._param_msg(name, NO_PARAM_INDEX))
            return
        self.options = options
        self._ap.set_options(options)
        self._broadcast(self._param_msg(name, NO_PARAM_INDEX))

    def _param_msg(self, name: str, index: int) -> MAVLinkMessage:
        p = params.BY_NAME[name]
        return _F.param_value_encode(name.encode(), params.value(self.options, name),
                                     p.mav_type, len(params.PARAMS), index)

    def _run_command(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        extra: list[MAVLinkMessage] = []
        result = self._commands.run(Command.from_msg(msg), self._channels[channel].streams,
                                    extra.append, now)
        self._ack(channel, msg, msg.command, result)
        for reply in extra:
            self._send(channel, reply)

    def _ack(self, channel: int, msg: MAVLinkMessage, command: int, result: int) -> None:
        self._send(channel, _F.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent()))

    def _flush_events(self, now: float) -> None:
        ev = self._ap.events.take()
        for severity, text in ev.texts:
            self._broadcast(statustext(severity, text))
        for seq in ev.items_reached:
            self._broadcast(_F.mission_item_reached_encode(seq))
        if ev.origin_set:
            msg = self._telemetry.gps_global_origin(now)
            if msg is not None:
                self._broadcast(msg)
        if ev.home_changed:
            msg = self._telemetry.home_position(now)
            if msg is not None:
                self._broadcast(msg)
        if ev.mission_current_changed:
            self._broadcast(self._telemetry.mission_current(now))

    def _guided_item(self, item: MissionItem, now: float) -> bool:
        """A guided waypoint (MISSION_ITEM current=2): ModeAuto::do_guided takes only
        NAV_WAYPOINT, and only in GUIDED; its altitude relative to home in *_RELATIVE_ALT."""
        if item.command != mavlink.MAV_CMD_NAV_WAYPOINT:
            return False
        alt = item.z
        if item.frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                          mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt += self._ap.home.alt_m
        return self._ap.guided_destination(GeoPoint(item.lat_deg, item.lon_deg, alt), now)

    def _home_item(self) -> MissionItem:
        home = self._ap.home
        return MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL,
                           command=mavlink.MAV_CMD_NAV_WAYPOINT, x=round(home.lat_deg * 1e7),
                           y=round(home.lon_deg * 1e7), z=home.alt_m)

    def _send(self, channel: int, msg: MAVLinkMessage) -> None:
        ch = self._channels.get(channel)
        if ch is not None:
            _append(ch, ch.codec.encode(msg))

    def _broadcast(self, msg: MAVLinkMessage) -> None:
        for ch in self._channels.values():
            _append(ch, ch.codec.encode(msg))


def _append(ch: _Channel, data: bytes) -> None:
    if len(ch.out) + len(data) <= MAX_QUEUED_BYTES:
        ch.out += data
