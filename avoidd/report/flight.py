"""A recorded flight as plain data: what the report shows, read from the tlog's messages and
the daemon's events, with no I/O (`read_flight` takes messages already decoded).

Only the autopilot's messages (the source of the first vehicle HEARTBEAT) make the track,
the armed and mode history and the mission: a ground station behind the same router may
send HEARTBEATs of its own and upload missions the daemon overhears.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from avoidd.geo import GeoPoint, geo_to_ned
from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.copter import mode_name
from avoidd.mavlink.mission_items import MissionItem

__all__ = ["FlightRecord", "MapTrace", "Text", "read_flight"]

_NOT_A_VEHICLE = (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)


@dataclass(frozen=True)
class Text:
    t_s: float
    severity: int
    text: str
    ours: bool  # sent by avoidd (else received: the autopilot's, or a ground station's)


@dataclass(frozen=True)
class MapTrace:
    """What the daemon had mapped, from a replay of the frames: every voxel occupied at
    some time (the top-down map), and at each sample the vehicle's position and its
    distance to the nearest voxel occupied then (NaN: nothing mapped near)."""

    resolution_m: float
    occupied_ned: np.ndarray  # (K, 3) voxel centres
    samples: np.ndarray  # (S, 5): t_s, clearance_m, north, east, down


@dataclass
class FlightRecord:
    """Times are seconds on the daemon's clock; `clock_to_wall_s` turns them into Unix time.
    `track` is (N, 7): t_s, north, east, down, vn, ve, vd from LOCAL_POSITION_NED;
    `true_track` (M, 4): t_s, north, east, down from the simulator's SIM_STATE, if any."""

    clock_to_wall_s: float = 0.0
    track: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    true_track: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    yaw: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # t_s, yaw_rad
    texts: list[Text] = field(default_factory=list)
    armed: list[tuple[float, bool]] = field(default_factory=list)  # each change
    modes: list[tuple[float, str]] = field(default_factory=list)  # each change
    mission: list[MissionItem] = field(default_factory=list)
    origin: GeoPoint | None = None
    home: GeoPoint | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    map: MapTrace | None = None
    first_s: float = 0.0
    last_s: float = 0.0

    @property
    def flights(self) -> list[tuple[float, float]]:
        """(armed, disarmed) of each flight; a flight still armed at the end ends there."""
        out, since = [], None
        for t_s, armed in self.armed:
            if armed and since is None:
                since = t_s
            elif not armed and since is not None:
                out.append((since, t_s))
                since = None
        if since is not None:
            out.append((since, self.last_s))
        return out


class _Mission:
    """The autopilot's mission as the daemon downloaded it: the last count and items."""

    def __init__(self) -> None:
        self.count: int | None = None
        self.items: dict[int, MissionItem] = {}
        self.complete: list[MissionItem] = []

    def on(self, msg: MAVLinkMessage) -> None:
        if getattr(msg, "mission_type", 0) != mavlink.MAV_MISSION_TYPE_MISSION:
            return
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self.count, self.items = msg.count, {}
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.count is not None:
            self.items[msg.seq] = MissionItem.from_msg(msg)
            if len(self.items) == self.count:
                self.complete = [self.items[s] for s in sorted(self.items)]


def _autopilot(heartbeat: MAVLinkMessage) -> bool:
    return heartbeat.type not in _NOT_A_VEHICLE and \
        heartbeat.autopilot != mavlink.MAV_AUTOPILOT_INVALID


def read_flight(messages: Iterable[tuple[float, MAVLinkMessage, bool]],
                events: list[dict[str, Any]] | None = None,
                clock_to_wall_s: float = 0.0) -> FlightRecord:
    """(t_s, message, sent by avoidd) in recorded order -> the flight's record."""
    rec = FlightRecord(clock_to_wall_s=clock_to_wall_s, events=list(events or []))
    track: list[tuple[float, ...]] = []
    true: list[tuple[float, float, float, float]] = []
    yaw: list[tuple[float, float]] = []
    last_boot_ms = None
    mission = _Mission()
    first = None
    autopilot: tuple[int, int] | None = None
    for t_s, msg, ours in messages:
        first = t_s if first is None else first
        rec.last_s = t_s
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            rec.texts.append(Text(t_s, msg.severity, msg.text, ours))
            continue
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if ours:
            continue
        if autopilot is None and kind == "HEARTBEAT" and _autopilot(msg):
            autopilot = source  # the first vehicle heard: only its messages count
        if source != autopilot:
            continue
        if kind == "HEARTBEAT":
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if not rec.armed or rec.armed[-1][1] != armed:
                rec.armed.append((t_s, armed))
            name = mode_name(msg.custom_mode)
            if not rec.modes or rec.modes[-1][1] != name:
                rec.modes.append((t_s, name))
        elif kind == "LOCAL_POSITION_NED" and msg.time_boot_ms != last_boot_ms:
            last_boot_ms = msg.time_boot_ms
            track.append((t_s, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        elif kind == "ATTITUDE":
            yaw.append((t_s, msg.yaw))
        elif kind == "SIM_STATE":
            true.append((t_s, msg.lat, msg.lon, msg.alt))
        elif kind == "GPS_GLOBAL_ORIGIN":
            rec.origin = GeoPoint(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3)
        elif kind == "HOME_POSITION":
            rec.home = GeoPoint(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3)
        else:
            mission.on(msg)
    rec.first_s = first if first is not None else 0.0
    rec.track = np.array(track, float).reshape(-1, 7)
    rec.mission = mission.complete
    rec.yaw = np.array(yaw, float).reshape(-1, 2)
    if true and rec.origin is not None:
        origin = rec.origin
        rec.true_track = np.array([(t, *geo_to_ned(origin, GeoPoint(lat, lon, alt)))
                                   for t, lat, lon, alt in true], float).reshape(-1, 4)
    return rec
