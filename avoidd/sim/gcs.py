"""A small sans-I/O ground station: the pilot in `avoidd demo` and in in-memory tests.

Like aioquic's connection it never touches a socket or a clock: `receive(data, now)` takes
bytes from the vehicle, API calls queue work, and `poll(now)` returns the bytes to send now
(heartbeat, answers, retries). It speaks as Mission Planner does: system 255, component 190.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.mission_items import MissionItem

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
HEARTBEAT_PERIOD_S = 1.0
RETRY_TIMEOUT_S = 1.0
MAX_TRIES = 5
STATUSTEXT_LEN = 50  # MAVLink: STATUSTEXT.text is char[50]

UploadState = Literal["idle", "in_progress", "accepted", "failed"]


@dataclass
class _PendingCommand:
    params: tuple[float, ...]
    confirmation: int
    deadline: float


class GroundStation:
    """MAVLink ground-control client for one vehicle (`target_system`, `target_component`)."""

    def __init__(self, target_system: int = 1, target_component: int = 1,
                 now: float = 0.0, signing_key: bytes | None = None) -> None:
        """`signing_key`: sign what it sends and drop unsigned frames, as Mission Planner does
        with a key; its timestamp starts low and catches up with the first signed frame."""
        self.target_system = target_system
        self.target_component = target_component
        self._codec = Codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        if signing_key is not None:
            self._codec.enable_signing(signing_key, link_id=0, timestamp=0,
                                       accept_unsigned=False)
        self._out: list[bytes] = []
        self._next_heartbeat = now

        self.last_ack: dict[int, int] = {}
        self.guided_acks: list[int] = []  # MISSION_ACK.type outside an upload (fly_to_here)
        self.command_timeouts: list[int] = []
        self.statustexts: list[tuple[float, int, int, int, str]] = []
        # (time, source component, name, value) of every NAMED_VALUE_FLOAT and PARAM_VALUE
        self.named_values: list[tuple[float, int, str, float]] = []
        self.param_values: list[tuple[float, int, str, float]] = []
        self.heartbeats: dict[tuple[int, int], Any] = {}
        self._local_position: tuple[float, float, float] | None = None
        self._commands: dict[int, _PendingCommand] = {}
        self._chunks: dict[tuple[int, int, int], str] = {}

        self._upload_items: list[MissionItem] = []
        self._upload_state: UploadState = "idle"
        self.upload_error: str | None = None
        self._upload_tries = 0
        self._upload_deadline = 0.0
        self._upload_last_sent = -1

    # ---- state seen from the vehicle

    @property
    def upload_state(self) -> UploadState:
        return self._upload_state

    @property
    def vehicle_mode(self) -> int | None:
        """HEARTBEAT.custom_mode of the autopilot (a CopterMode value), None before one arrives."""
        hb = self._autopilot_heartbeat()
        return None if hb is None else hb.custom_mode

    @property
    def vehicle_armed(self) -> bool:
        hb = self._autopilot_heartbeat()
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def local_position(self) -> tuple[float, float, float] | None:
        """Latest LOCAL_POSITION_NED (x north, y east, z down, metres) from the vehicle."""
        return self._local_position

    @property
    def pending_commands(self) -> frozenset[int]:
        """Commands sent and still waiting for a COMMAND_ACK."""
        return frozenset(self._commands)

    @property
    def bad_frames(self) -> int:
        """Frames received that failed to parse (garbage, bad CRC)."""
        return self._codec.bad_frames

    def get_timer(self) -> float:
        """The latest `now` by which `poll` must be called again (heartbeat or a retry)."""
        deadlines = [self._next_heartbeat, *(c.deadline for c in self._commands.values())]
        if self._upload_state == "in_progress":
            deadlines.append(self._upload_deadline)
        return min(deadlines)

    # ---- I/O

    def receive(self, data: bytes, now: float) -> None:
        """Take bytes from the vehicle link; garbage is counted in `bad_frames` and dropped."""
        for msg in self._codec.decode(data):
            self._handle(msg, now)

    def poll(self, now: float) -> bytes:
        """Everything to send at `now`: queued answers, due heartbeat, due retries."""
        if now >= self._next_heartbeat:
            self._send(self._codec.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE,
            ))
            self._next_heartbeat += HEARTBEAT_PERIOD_S
            if self._next_heartbeat <= now:
                self._next_heartbeat = now + HEARTBEAT_PERIOD_S
        self._retry_commands(now)
        self._retry_upload(now)
        out, self._out = b"".join(self._out), []
        return out

    # ---- commands

    def command(self, command: int, params: tuple[float, ...], now: float) -> None:
        """Send COMMAND_LONG; resent with confirmation+1 every second until a COMMAND_ACK."""
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        full = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        pending = _PendingCommand(full, confirmation=0, deadline=now + RETRY_TIMEOUT_S)
        self._commands[command] = pending
        self._send_command(command, pending)

    def arm(self, now: float) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), now)

    def disarm(self, now: float) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,), now)

    def set_mode(self, mode: int, now: float) -> None:
        """Set an ArduPilot mode by its custom_mode number (CopterMode)."""
        # MAVLink: MAV_CMD_DO_SET_MODE param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = mode.
        self.command(mavlink.MAV_CMD_DO_SET_MODE,
                     (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode)), now)

    def takeoff(self, alt_m: float, now: float) -> None:
        """Take off to `alt_m` metres above home (param7), as ArduPilot Copter reads it."""
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0.0,) * 6 + (float(alt_m),), now)

    def fly_to_here(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """A goal picked on the map, as MAVProxy's `guided LAT LON ALT` and Mission Planner's
        "Fly To Here" send it: MISSION_ITEM_INT with current=2, `alt_m` above home. The
        vehicle answers with a MISSION_ACK (kept in `guided_acks`)."""
        self._send(self._codec.mav.mission_item_int_encode(
            self.target_system, self.target_component, 0,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0,
            0.0, 0.0, 0.0, 0.0, round(lat_deg * 1e7), round(lon_deg * 1e7), float(alt_m)))

    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """A goal as QGroundControl's "Go to location" sends it: COMMAND_INT
        MAV_CMD_DO_REPOSITION, `alt_m` above home (answered by COMMAND_ACK, `last_ack`)."""
        self._send(self._codec.mav.command_int_encode(
            self.target_system, self.target_component,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
            -1.0, 0.0, 0.0, math.nan, round(lat_deg * 1e7), round(lon_deg * 1e7),
            float(alt_m)))

    def _send_command(self, command: int, pending: _PendingCommand) -> None:
        self._send(self._codec.mav.command_long_encode(
            self.target_system, self.target_component, command, pending.confirmation,
            *pending.params,
        ))

    def _retry_commands(self, now: float) -> None:
        for command, pending in list(self._commands.items()):
            if now < pending.deadline:
                continue
            if pending.confirmation + 1 >= MAX_TRIES:
                del self._commands[command]
                self.command_timeouts.append(command)
                continue
            pending.confirmation += 1
            pending.deadline = now + RETRY_TIMEOUT_S
            self._send_command(command, pending)

    # ---- mission upload

    def upload_mission(self, items: list[MissionItem], now: float) -> None:
        """Start the MAVLink mission upload; item i must have seq i (item 0 is home)."""
        for index, item in enumerate(items):
            if item.seq != index:
                raise ValueError(f"item {index} has seq {item.seq}; upload needs seq 0, 1, 2...")
        self._upload_items = list(items)
        self._upload_state = "in_progress"
        self.upload_error = None
        self._upload_tries = 0
        self._upload_last_sent = -1
        self._send_count(now)

    def _send_count(self, now: float) -> None:
        self._upload_tries += 1
        self._upload_deadline = now + RETRY_TIMEOUT_S
        self._send(self._codec.mav.mission_count_encode(
            self.target_system, self.target_component, len(self._upload_items),
            mavlink.MAV_MISSION_TYPE_MISSION,
        ))

    def _retry_upload(self, now: float) -> None:
        # MAVLink mission protocol: the vehicle re-requests lost items itself; the GCS only
        # restarts with MISSION_COUNT when the vehicle has gone silent.
        if self._upload_state != "in_progress" or now < self._upload_deadline:
            return
        if self._upload_tries >= MAX_TRIES:
            self._upload_state = "failed"
            self.upload_error = (
                f"mission upload timed out: no answer after {MAX_TRIES} tries "
                f"(last item sent: {self._upload_last_sent})"
            )
            return
        self._send_count(now)

    def _on_mission_request(self, msg: MAVLinkMessage, now: float) -> None:
        if self._upload_state != "in_progress" or not 0 <= msg.seq < len(self._upload_items):
            return
        self._upload_deadline = now + RETRY_TIMEOUT_S
        self._upload_last_sent = max(self._upload_last_sent, msg.seq)
        self._send(self._upload_items[msg.seq].to_msg(
            self._codec.mav, self.target_system, self.target_component,
        ))

    def _on_mission_ack(self, msg: MAVLinkMessage) -> None:
        if self._upload_state != "in_progress":
            self.guided_acks.append(msg.type)
            return
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            # An ACCEPTED before the last item went out is a stale ACK of an earlier transfer.
            if self._upload_last_sent == len(self._upload_items) - 1:
                self._upload_state = "accepted"
            return
        entry = mavlink.enums["MAV_MISSION_RESULT"].get(msg.type)
        name = entry.name if entry else f"MAV_MISSION_RESULT {msg.type}"
        self._upload_state = "failed"
        self.upload_error = f"vehicle rejected the mission: {name}"

    # ---- dispatch

    def _send(self, msg: MAVLinkMessage) -> None:
        self._out.append(self._codec.encode(msg))

    def send_bytes(self, data: bytes) -> None:
        """Frames built elsewhere (another MAVLink library, as MAVProxy would send them)
        go out with the next `poll`."""
        self._out.append(bytes(data))

    def _from_vehicle(self, msg: MAVLinkMessage) -> bool:
        if msg.get_srcSystem() != self.target_system:
            return False
        return self.target_component == 0 or msg.get_srcComponent() == self.target_component

    def _to_us(self, msg: MAVLinkMessage) -> bool:
        return (msg.target_system in (0, GCS_SYSTEM_ID)
                and msg.target_component in (0, GCS_COMPONENT_ID))

    def _autopilot_heartbeat(self) -> Any:
        if self.target_component != 0:
            return self.heartbeats.get((self.target_system, self.target_component))
        for (system, _), hb in self.heartbeats.items():
            if system == self.target_system and hb.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                return hb
        return None

    def _on_statustext(self, msg: MAVLinkMessage, now: float) -> None:
        """Record a STATUSTEXT, joining MAVLink 2 chunks (same non-zero id, chunk_seq 0, 1...)."""
        text = msg.text
        if isinstance(text, bytes):
            text = text.decode("utf-8", errors="replace")
        final = "\x00" in text or len(text) < STATUSTEXT_LEN
        text = text.split("\x00", 1)[0]
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.id:
            key = (*src, msg.id)
            text = self._chunks.pop(key, "") + text
            if not final:
                self._chunks[key] = text
                return
        self.statustexts.append((now, *src, msg.severity, text))

    def _handle(self, msg: MAVLinkMessage, now: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.heartbeats[(msg.get_srcSystem(), msg.get_srcComponent())] = msg
        elif kind == "STATUSTEXT":
            self._on_statustext(msg, now)
        elif kind == "NAMED_VALUE_FLOAT":
            self.named_values.append((now, msg.get_srcComponent(), msg.name, msg.value))
        elif kind == "PARAM_VALUE":
            self.param_values.append((now, msg.get_srcComponent(), msg.param_id,
                                      msg.param_value))
        elif not self._from_vehicle(msg):
            return
        elif kind == "LOCAL_POSITION_NED":
            self._local_position = (msg.x, msg.y, msg.z)
        elif kind == "COMMAND_ACK":
            if msg.target_system in (0, GCS_SYSTEM_ID):
                self.last_ack[msg.command] = msg.result
                self._commands.pop(msg.command, None)
        elif kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            if self._to_us(msg) and msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
                self._on_mission_request(msg, now)
        elif (kind == "MISSION_ACK" and self._to_us(msg)
              and msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION):
            self._on_mission_ack(msg)
