"""The companion side of the MAVLink link as a sans-I/O state machine.

Bytes and `now` go in (`receive`), bytes come out (`poll`), and what happened comes out as
events. It owns everything protocol: our HEARTBEAT, finding the autopilot, stream rates,
TIMESYNC, commands and their ACKs, mission download and change detection, STATUSTEXT and the
setpoint encoding. It decides nothing about flying: that is the mission sequencer's job.

Who is listened to: only the adopted autopilot's (system, component) changes state (position,
attitude, mode, ACKs, mission items). Of a ground station's messages (a configured GCS system
id, or another component of the autopilot's system) only the parameter protocol addressed to
our component is taken, as `ParamRequest` events for the companion to answer (avoidd's own
parameters, avoidd.tuning), and guided goals to the autopilot, as `GuidedTarget` events
(avoidd.mission.gcs_goal); the rest is heard and ignored. A message from any other system
is dropped and counted in `dropped_foreign`. With signing, every frame sent is signed, and a
frame received without a valid signature is dropped by the codec and counted in
`dropped_unsigned`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import deque
from dataclasses import dataclass

from avoidd.geo import GeoPoint
from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.commands import CommandOutcome, CommandTracker
from avoidd.mavlink.fence import FENCE_PARAMS
from avoidd.mavlink.mission_download import DownloadState, MissionDownload
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.setpoints import Setpoint, encode_setpoint
from avoidd.mavlink.signing import TICKS_PER_S, SigningSettings
from avoidd.mavlink.timesync import TimeSync
from avoidd.mavlink.vehicle_state import VehicleState

log = logging.getLogger(__name__)

STATUSTEXT_PREFIX = "avoidd: "
_STATUSTEXT_LEN = 50  # MAVLink: STATUSTEXT.text is char[50]
_HEARTBEAT_PERIOD_S = 1.0
_TIMESYNC_PERIOD_S = 1.0
# The autopilot's HEARTBEAT carries its mode: at 1 Hz a pilot's mode change would reach us
# up to a second late, so we ask for it at 10 Hz and stop streaming within ~0.1 s.
_HEARTBEAT_RATE_HZ = 10.0
# HOME_POSITION and GPS_GLOBAL_ORIGIN as streams rather than one-shot requests: the origin
# does not exist until the EKF has a position, and home moves when the vehicle arms.
_SLOW_STREAMS_HZ = {
    "EXTENDED_SYS_STATE": 2.0,
    "SYS_STATUS": 1.0,
    "HOME_POSITION": 1.0,
    "GPS_GLOBAL_ORIGIN": 0.5,
    "MISSION_CURRENT": 1.0,
    # The autopilot's guided target: how a goal set from the GCS map reaches us on a link
    # that carries no GCS traffic (avoidd.mission.gcs_goal).
    "POSITION_TARGET_GLOBAL_INT": 4.0,
}
# Autopilot parameters whose values the daemon checks (the companion judges them): asked for
# once the link is up, again every _PARAM_RETRY_S until answered, at most _PARAM_TRIES times.
PARAMS_CHECKED = ("GUID_TIMEOUT", *FENCE_PARAMS)
_PARAM_RETRY_S = 2.0
_PARAM_TRIES = 3
_DROP_LOG_PERIOD_S = 10.0  # dropped frames are logged at most this often
_AUTOPILOT_TYPES_EXCLUDED = {
    mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_GIMBAL,
    mavlink.MAV_TYPE_ADSB, mavlink.MAV_TYPE_CAMERA,
}


@dataclass(frozen=True)
class LinkUp:
    system_id: int
    component_id: int


@dataclass(frozen=True)
class LinkLost:
    silent_s: float


@dataclass(frozen=True)
class ParamValue:
    """A PARAM_VALUE of one of PARAMS_CHECKED, from the autopilot."""

    name: str
    value: float


@dataclass(frozen=True)
class ParamRequest:
    """A ground station's PARAM_REQUEST_LIST ("list"), PARAM_REQUEST_READ ("read": by
    `name`, or by `index` when it is not -1) or PARAM_SET ("set" `name` to `value`),
    addressed to our component, or a list or read by name addressed to every component."""

    kind: str
    name: str = ""
    index: int = -1
    value: float = math.nan


@dataclass(frozen=True)
class GuidedTarget:
    """The autopilot's POSITION_TARGET_GLOBAL_INT: where its GUIDED mode is flying to (AMSL).
    ArduPilot Copter sends it only for a position target (ModeGuided::get_wp), so a target
    set with a velocity, as avoidd's own legs are, is never reported."""

    point: GeoPoint


@dataclass(frozen=True)
class MissionLoaded:
    items: tuple[MissionItem, ...]
    changed: bool


@dataclass(frozen=True)
class MissionDownloadFailed:
    reason: str


@dataclass(frozen=True)
class CommandDone:
    outcome: CommandOutcome


Event = (LinkUp | LinkLost | MissionLoaded | MissionDownloadFailed | CommandDone | ParamValue
         | ParamRequest | GuidedTarget)
_AMSL_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
_GOAL_MESSAGES = {"MISSION_ITEM", "MISSION_ITEM_INT", "COMMAND_INT", "COMMAND_LONG",
                  "SET_POSITION_TARGET_GLOBAL_INT"}
_RELATIVE_FRAMES = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_PARAM_REQUESTS = {"PARAM_REQUEST_LIST": "list", "PARAM_REQUEST_READ": "read",
                   "PARAM_SET": "set"}


@dataclass(frozen=True)
class SessionSettings:
    """What the session needs from the config (see avoidd.config for meaning, defaults and
    ranges; avoidd.settings_from_config builds it)."""

    system_id: int
    component_id: int
    autopilot_system_id: int
    autopilot_component_id: int
    heartbeat_timeout_s: float
    pose_rate_hz: float
    attitude_rate_hz: float
    command_timeout_s: float
    command_retries: int
    mission_refresh_s: float
    mission_item_timeout_s: float
    mission_item_retries: int
    gcs_system_ids: tuple[int, ...]
    signing: SigningSettings | None  # None: no signing


def _plan_of(items: tuple[MissionItem, ...]) -> tuple[tuple, ...]:
    """What makes two downloads the same mission: item 0 is home on ArduPilot and moves when
    the vehicle arms, and `current` only marks progress; neither is a change of plan. NaN
    compares equal to NaN here, or an item holding one would make
    every download a new mission."""
    return tuple(tuple(_same(v) for v in dataclasses.astuple(dataclasses.replace(item, current=0)))
                 for item in items[1:])


def _same(value: object) -> object:
    return "NaN" if isinstance(value, float) and math.isnan(value) else value


class CompanionSession:
    def __init__(self, settings: SessionSettings, now: float) -> None:
        self.settings = settings
        self.codec = Codec(settings.system_id or 1, settings.component_id)
        if settings.signing is not None:
            sg = settings.signing
            self.codec.enable_signing(sg.key, sg.link_id, sg.start_timestamp,
                                     accept_unsigned=sg.accept_unsigned)
        self.state = VehicleState()
        self.timesync = TimeSync()
        self.commands = CommandTracker(settings.command_timeout_s, settings.command_retries)
        self.events: deque[Event] = deque()
        self.system_status = mavlink.MAV_STATE_BOOT
        self.autopilot: tuple[int, int] | None = None
        self.link_up = False
        self.mission: tuple[MissionItem, ...] | None = None
        self.messages_in = 0
        self.setpoints_sent = 0
        self._text_id = 0  # the last multi-chunk STATUSTEXT's id (1..65535, then again)
        self.dropped_foreign = 0
        self.whole_frames = False  # each receive() holds whole frames (a UDP datagram)
        self._start_s = now
        self._next_drop_log_s = now
        self._drops_logged = (0, 0)
        self._out: list[bytes] = []
        self._next_heartbeat_s = now
        self._next_timesync_s = math.inf
        self._next_mission_check_s = math.inf
        self.params: dict[str, float] = {}
        self._param_tries = 0
        self._next_param_s = math.inf
        self._download: MissionDownload | None = None
        self._last_total: int | None = None

    # -- input ---------------------------------------------------------------------------------

    @property
    def dropped_unsigned(self) -> int:
        """Frames dropped for a missing or wrong signature (signing on only)."""
        return self.codec.rejected_frames

    @property
    def dropped_bad(self) -> int:
        """Frames dropped as unparseable: garbage, bad CRC, unknown message id."""
        return self.codec.bad_frames

    def receive(self, data: bytes, now: float) -> bool:
        """Parse and act on `data`; True when it held a frame of the adopted autopilot's
        (CRC good, signed if signing is on) with the link up: where it came from is where
        the autopilot is (the transport pins a UDP peer on it)."""
        self._advance_signing_clock(now)
        if self.whole_frames:
            self.codec.drop_partial()
        heard = False
        for msg in self.codec.decode(data):
            self.messages_in += 1
            heard = self._handle(msg, now) or heard
        self._log_drops(now)
        return heard and self.link_up

    def _handle(self, msg: MAVLinkMessage, now: float) -> bool:
        """Act on one message; True when it was the autopilot's."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._is_foreign(src[0]):
            self.dropped_foreign += 1
            return False
        kind = msg.get_type()
        if self.autopilot is None:
            if kind == "HEARTBEAT" and self._is_autopilot_heartbeat(msg, src):
                self._adopt_autopilot(src)
            else:
                return False
        if src != self.autopilot:
            self._from_other(msg, kind)
            return False
        self._from_autopilot(msg, kind, now)
        return True

    def _from_other(self, msg: MAVLinkMessage, kind: str) -> None:
        """A ground station's parameter requests to us become ParamRequest events, and its
        guided goals to the autopilot (heard behind a router) GuidedTarget events."""
        if kind in _GOAL_MESSAGES:
            point = self._gcs_goal(msg, kind)
            if point is not None and self.link_up:
                self.events.append(GuidedTarget(point))
            return
        request = _PARAM_REQUESTS.get(kind)
        if request is None or not self.link_up or msg.target_system != self.codec.system_id:
            return
        ours = msg.target_component == self.codec.component_id
        if not ours and (request == "set" or msg.target_component != 0):
            return
        name = str(getattr(msg, "param_id", "")).rstrip("\x00")
        if request == "list":
            self.events.append(ParamRequest("list"))
        elif request == "read":
            # To every component, an index means each one's own: only a name is ours.
            index = int(msg.param_index) if ours else -1
            self.events.append(ParamRequest("read", name, index))
        else:
            self.events.append(ParamRequest("set", name, value=float(msg.param_value)))

    def param_value(self, name: str, value: float, index: int, count: int) -> None:
        """Send one of our parameters (PARAM_VALUE, a float): the answer to a request."""
        self.send(self.codec.mav.param_value_encode(
            name.encode("ascii"), value, mavlink.MAV_PARAM_TYPE_REAL32, count, index))

    def _from_autopilot(self, msg: MAVLinkMessage, kind: str, now: float) -> None:
        if kind == "HEARTBEAT" and not self.link_up:
            self._on_link_up(now)
        self.state.update(msg, now)
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            self.timesync.observe(boot_ms, now)
        if kind == "COMMAND_ACK":
            if getattr(msg, "target_system", 0) not in (0, self.codec.system_id):
                return
            if getattr(msg, "target_component", 0) not in (0, self.codec.component_id):
                return
            outcome = self.commands.on_ack(msg, now)
            if outcome is not None:
                self.events.append(CommandDone(outcome))
        elif kind == "TIMESYNC":
            self._on_timesync(msg, now)
        elif kind == "PARAM_VALUE":
            name = str(msg.param_id).rstrip("\x00")
            if name in PARAMS_CHECKED and math.isfinite(msg.param_value):
                self.params[name] = float(msg.param_value)
                self.events.append(ParamValue(name, float(msg.param_value)))
        elif kind == "MISSION_CURRENT":
            self._on_mission_current(msg.total, now)
        elif kind == "POSITION_TARGET_GLOBAL_INT":
            self._on_guided_target(msg)
        elif kind.startswith("MISSION_") and self._download is not None:
            target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
            if target in ((0, 0), (self.codec.system_id, self.codec.component_id)):
                self._queue(self._download.on_message(msg, now))
                self._check_download()

    def _is_foreign(self, system_id: int) -> bool:
        """Neither the autopilot's system (ours too), nor a ground station. Until an autopilot
        is adopted, and when none is configured, any system might turn out to be it."""
        if system_id in self.settings.gcs_system_ids:
            return False
        autopilot = self.autopilot[0] if self.autopilot else self.settings.autopilot_system_id
        ours = self.settings.system_id or autopilot
        return autopilot != 0 and system_id not in (autopilot, ours)

    def _log_drops(self, now: float) -> None:
        drops = (self.dropped_unsigned, self.dropped_foreign)
        if drops == self._drops_logged or now < self._next_drop_log_s:
            return
        self._drops_logged = drops
        self._next_drop_log_s = now + _DROP_LOG_PERIOD_S
        log.warning("dropped so far: %d frames unsigned or wrongly signed, %d messages from "
                    "foreign systems, %d unparseable frames", *drops, self.dropped_bad)

    def _advance_signing_clock(self, now: float) -> None:
        """The signing timestamp follows our monotonic `now` from its start value."""
        signing = self.settings.signing
        if signing is not None:
            self.codec.advance_signing_clock(
                signing.start_timestamp + int((now - self._start_s) * TICKS_PER_S))

    def _is_autopilot_heartbeat(self, msg: MAVLinkMessage, src: tuple[int, int]) -> bool:
        s = self.settings
        return (
            msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.type not in _AUTOPILOT_TYPES_EXCLUDED
            and src[1] == s.autopilot_component_id
            and s.autopilot_system_id in (0, src[0])
        )

    def _adopt_autopilot(self, src: tuple[int, int]) -> None:
        self.autopilot = src
        if self.settings.system_id == 0:
            self.codec.mav.srcSystem = src[0]
        log.info("autopilot found: system %d component %d", *src)

    def _on_link_up(self, now: float) -> None:
        self.link_up = True
        assert self.autopilot is not None
        self.events.append(LinkUp(*self.autopilot))
        self._request_streams(now)
        self._next_timesync_s = now
        self._next_mission_check_s = now
        self._next_param_s = now

    def _on_timesync(self, msg: MAVLinkMessage, now: float) -> None:
        if msg.tc1 == 0:
            # The autopilot is syncing to us: answer with our clock (MAVLink TIMESYNC).
            self.send(self.codec.mav.timesync_encode(int(now * 1e9), msg.ts1))
        else:
            self.timesync.on_reply(msg.tc1, msg.ts1, now)

    def _gcs_goal(self, msg: MAVLinkMessage, kind: str) -> GeoPoint | None:
        """Where a GCS's guided goal to the autopilot goes, as ArduPilot Copter would take
        it in GUIDED: a MISSION_ITEM(_INT) NAV_WAYPOINT with current=2, a COMMAND_INT
        MAV_CMD_DO_REPOSITION (or a COMMAND_LONG one), a SET_POSITION_TARGET_GLOBAL_INT
        with a position."""
        assert self.autopilot is not None
        if msg.target_system != self.autopilot[0] or \
                msg.target_component not in (0, self.autopilot[1]):
            return None
        if kind.startswith("MISSION_ITEM"):
            if msg.current != 2 or msg.command != mavlink.MAV_CMD_NAV_WAYPOINT:
                return None
            scale = 1e7 if kind == "MISSION_ITEM_INT" else 1.0
            return self._global_point(msg.frame, msg.x / scale, msg.y / scale, msg.z)
        if kind == "COMMAND_INT":
            if msg.command != mavlink.MAV_CMD_DO_REPOSITION:
                return None
            return self._global_point(msg.frame, msg.x / 1e7, msg.y / 1e7, msg.z)
        if kind == "COMMAND_LONG":  # taken as a COMMAND_INT relative to home by ArduPilot
            if msg.command != mavlink.MAV_CMD_DO_REPOSITION:
                return None
            return self._global_point(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, msg.param5,
                                      msg.param6, msg.param7)
        if msg.type_mask & 0b111:
            return None
        return self._global_point(msg.coordinate_frame, msg.lat_int / 1e7, msg.lon_int / 1e7,
                                  msg.alt)

    def _global_point(self, frame: int, lat: float, lon: float, alt: float
                      ) -> GeoPoint | None:
        """An AMSL point from a global frame (AMSL or relative to home), or None: another
        frame, no home yet, or not finite."""
        alt = float(alt)
        if frame in _RELATIVE_FRAMES:
            if self.state.home is None:
                return None
            alt += self.state.home.value.geo.alt_m
        elif frame not in _AMSL_FRAMES:
            return None
        if not (math.isfinite(alt) and -90 <= lat <= 90 and -180 <= lon <= 180):
            return None
        return GeoPoint(lat, lon, alt)

    def _on_guided_target(self, msg: MAVLinkMessage) -> None:
        """Only a position in an AMSL frame (ArduPilot reports MAV_FRAME_GLOBAL) or relative
        to home is taken; a target without a position, or not finite, is no goal."""
        if msg.type_mask & 0b111:
            return
        point = self._global_point(msg.coordinate_frame, msg.lat_int / 1e7, msg.lon_int / 1e7,
                                   msg.alt)
        if point is not None:
            self.events.append(GuidedTarget(point))

    def _on_mission_current(self, total: int, now: float) -> None:
        # ArduPilot leaves mission_id at 0, so a changed item count is our cheap change signal.
        if self._last_total is not None and total != self._last_total:
            self._next_mission_check_s = now
        self._last_total = total

    # -- output --------------------------------------------------------------------------------

    def poll(self, now: float) -> bytes:
        """Run timers and return every byte to send now."""
        self._advance_signing_clock(now)
        if now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + _HEARTBEAT_PERIOD_S
            self.send(self.codec.mav.heartbeat_encode(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                0, 0, self.system_status))
        self._check_link(now)
        if self.link_up:
            self._poll_timesync(now)
            self._poll_params(now)
            self._poll_commands(now)
            self._poll_mission(now)
        out = b"".join(self._out)
        self._out.clear()
        return out

    def send(self, msg: MAVLinkMessage) -> None:
        self._out.append(self.codec.encode(msg))

    def _queue(self, msgs: list[MAVLinkMessage]) -> None:
        for msg in msgs:
            self.send(msg)

    def _check_link(self, now: float) -> None:
        silent = self.state.age("heartbeat", now)
        if self.link_up and silent > self.settings.heartbeat_timeout_s:
            self.link_up = False
            self._download = None
            self.events.append(LinkLost(silent))
            log.warning("autopilot silent for %.1f s: link lost", silent)

    def _poll_timesync(self, now: float) -> None:
        if now >= self._next_timesync_s:
            self._next_timesync_s = now + (
                _TIMESYNC_PERIOD_S if self.timesync.synced else _TIMESYNC_PERIOD_S / 4)
            self.send(self.codec.mav.timesync_encode(*self.timesync.request(now)))

    def _poll_params(self, now: float) -> None:
        missing = [name for name in PARAMS_CHECKED if name not in self.params]
        if not missing or now < self._next_param_s or self._param_tries >= _PARAM_TRIES:
            return
        self._param_tries += 1
        self._next_param_s = now + _PARAM_RETRY_S
        assert self.autopilot is not None
        for name in missing:
            self.send(self.codec.mav.param_request_read_encode(*self.autopilot,
                                                               name.encode(), -1))

    def _poll_commands(self, now: float) -> None:
        due, expired = self.commands.poll(now)
        assert self.autopilot is not None
        for command, params, confirmation in due:
            self.send(self.codec.mav.command_long_encode(
                *self.autopilot, command, confirmation, *params))
        for outcome in expired:
            self.events.append(CommandDone(outcome))

    def _poll_mission(self, now: float) -> None:
        s = self.settings
        if self._download is None and now >= self._next_mission_check_s:
            assert self.autopilot is not None
            self._download = MissionDownload(
                self.codec.mav, *self.autopilot, now,
                s.mission_item_timeout_s, s.mission_item_retries)
            self._next_mission_check_s = now + s.mission_refresh_s
        if self._download is not None:
            self._queue(self._download.poll(now))
            self._check_download()

    def _check_download(self) -> None:
        dl = self._download
        if dl is None or not dl.finished:
            return
        self._download = None
        if dl.state == DownloadState.FAILED:
            self.events.append(MissionDownloadFailed(dl.error or "unknown"))
            return
        items = tuple(dl.result())
        changed = self.mission is None or _plan_of(self.mission) != _plan_of(items)
        self.mission = items
        self.events.append(MissionLoaded(items, changed))

    def _request_streams(self, now: float) -> None:
        rates = {
            "HEARTBEAT": _HEARTBEAT_RATE_HZ,
            "LOCAL_POSITION_NED": self.settings.pose_rate_hz,
            "ATTITUDE": self.settings.attitude_rate_hz,
            **_SLOW_STREAMS_HZ,
        }
        for name, rate_hz in rates.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, 1e6 / rate_hz), now)

    # -- API for the sequencer -----------------------------------------------------------------

    def command(self, command: int, params: tuple[float, ...], now: float) -> None:
        self.commands.submit(command, params, now)

    def set_mode(self, mode: int, now: float) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MODE,
                     (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode), now)

    def refresh_mission(self, now: float) -> None:
        self._next_mission_check_s = now

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Send `avoidd: text` to the GCS, split into 50-character chunks when longer."""
        data = (STATUSTEXT_PREFIX + text).encode("ascii", "replace")
        chunks = [data[i:i + _STATUSTEXT_LEN] for i in range(0, len(data), _STATUSTEXT_LEN)]
        if len(chunks) == 1:
            self.send(self.codec.mav.statustext_encode(severity, chunks[0]))
            return
        self._text_id = self._text_id % 0xFFFF + 1  # 0 means 'not chunked'
        text_id = self._text_id
        for seq, chunk in enumerate(chunks):
            self.send(self.codec.mav.statustext_encode(severity, chunk, text_id, seq))

    def send_setpoint(self, sp: Setpoint, now: float) -> None:
        assert self.autopilot is not None
        self.send(encode_setpoint(self.codec.mav, sp, self.boot_ms(now), *self.autopilot))
        self.setpoints_sent += 1

    def boot_ms(self, now: float) -> int:
        return int((now - self._start_s) * 1000)

    def pop_events(self) -> list[Event]:
        events = list(self.events)
        self.events.clear()
        return events
