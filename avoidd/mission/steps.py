"""Turn stored mission items into steps in local NED that the sequencer can fly.

Global items are placed from the EKF origin (GPS_GLOBAL_ORIGIN, the zero of
LOCAL_POSITION_NED) with their altitude taken relative to home for the *_RELATIVE_ALT frames,
as ArduPilot does. Anything we cannot fly safely becomes a `Skip` with the reason, so the pilot
is told instead of the item being silently dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.geo import GeoPoint, geo_to_ned
from avoidd.geometry import NED
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem

_RELATIVE = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_ABSOLUTE = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
_TERRAIN = {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
_LOCAL = {mavlink.MAV_FRAME_LOCAL_NED}

# Highest altitude above home an item may ask for: the most planning.max_altitude_m allows.
# Beyond it is a typo or a corrupt item (float32 goes to 3.4e38), not somewhere to fly.
MAX_ALTITUDE_M = 1000.0


class MissionError(ValueError):
    """A mission that cannot be flown as a whole (its items are misnumbered)."""


@dataclass(frozen=True)
class Takeoff:
    seq: int
    altitude_m: float  # above home


@dataclass(frozen=True)
class Waypoint:
    seq: int
    position: NED  # north/east are NaN when keep_horizontal: a (0, 0) lat/lon item flies
    # to its altitude where the vehicle is
    hold_s: float
    keep_horizontal: bool = False


@dataclass(frozen=True)
class ChangeSpeed:
    seq: int
    speed_m_s: float | None  # None: unchanged (MAVLink: -1)


@dataclass(frozen=True)
class Land:
    seq: int
    position: NED | None  # None: land where the vehicle is


@dataclass(frozen=True)
class ReturnToLaunch:
    seq: int


@dataclass(frozen=True)
class Skip:
    seq: int
    reason: str


Step = Takeoff | Waypoint | ChangeSpeed | Land | ReturnToLaunch | Skip


@dataclass(frozen=True)
class Frame:
    """Where local NED sits: the EKF origin and home (both geodetic, AMSL altitudes)."""

    origin: GeoPoint
    home: GeoPoint


def _position(item: MissionItem, frame: Frame) -> tuple[NED | None, str | None]:
    """NED of an item's location, or (None, reason). (0, 0) lat/lon means 'here'."""
    if not (math.isfinite(item.x) and math.isfinite(item.y)):
        names = "x/y" if item.frame in _LOCAL else "latitude/longitude"
        return None, f"non-finite {names} ({item.x}, {item.y})"
    if not math.isfinite(item.z):
        return None, f"non-finite altitude ({item.z})"
    if item.frame in _LOCAL:
        return (float(item.x), float(item.y), float(item.z)), None
    if item.frame in _TERRAIN:
        return None, "terrain altitude unsupported"
    if item.frame not in _RELATIVE | _ABSOLUTE:
        entry = mavlink.enums["MAV_FRAME"].get(item.frame)
        return None, f"frame {entry.name if entry else item.frame} unsupported"
    if not (-90.0 <= item.lat_deg <= 90.0 and -180.0 <= item.lon_deg <= 180.0):
        return None, f"latitude/longitude out of range ({item.lat_deg}, {item.lon_deg})"
    alt_amsl = item.z + frame.home.alt_m if item.frame in _RELATIVE else item.z
    if item.x == 0 and item.y == 0:
        return (math.nan, math.nan, frame.origin.alt_m - alt_amsl), None
    return geo_to_ned(frame.origin, GeoPoint(item.lat_deg, item.lon_deg, alt_amsl)), None


def to_step(item: MissionItem, frame: Frame) -> Step:
    cmd = item.command
    if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
        alt = item.z if item.frame not in _ABSOLUTE else item.z - frame.home.alt_m
        if not math.isfinite(alt) or alt <= 0:
            return Skip(item.seq, f"takeoff altitude {alt:g} m is not above home")
        if alt > MAX_ALTITUDE_M:
            return Skip(item.seq, f"takeoff altitude {alt:g} m is over {MAX_ALTITUDE_M:g} m")
        return Takeoff(item.seq, alt)
    if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
        pos, why = _position(item, frame)
        if pos is None:
            return Skip(item.seq, why or "bad position")
        above_home = frame.origin.alt_m - frame.home.alt_m - pos[2]
        if above_home < 0.5:
            return Skip(item.seq, f"altitude {-pos[2]:.1f} m (NED) is below 0.5 m above home")
        if above_home > MAX_ALTITUDE_M:
            return Skip(item.seq, f"altitude {above_home:g} m above home is over "
                                  f"{MAX_ALTITUDE_M:g} m")
        hold = max(0.0, item.param1) if math.isfinite(item.param1) else 0.0
        keep = math.isnan(pos[0])
        return Waypoint(item.seq, pos, hold, keep_horizontal=keep)
    if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = item.param2
        if not math.isfinite(speed):
            return Skip(item.seq, "speed is not a number")
        return ChangeSpeed(item.seq, None if speed <= 0 else speed)
    if cmd == mavlink.MAV_CMD_NAV_LAND:
        if item.x == 0 and item.y == 0:
            return Land(item.seq, None)
        pos, why = _position(item, frame)
        if pos is None:
            return Skip(item.seq, why or "bad position")
        return Land(item.seq, pos)
    if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return ReturnToLaunch(item.seq)
    return Skip(item.seq, f"{item.command_name().removeprefix('MAV_CMD_')} unsupported")


@dataclass(frozen=True)
class Bounds:
    """How far a mission may reach: each leg at most `max_leg_m` long (from home for the
    first), nothing above `ceiling_m` above home, nothing beyond `radius_m` from home
    (None: no fence). Home is `home` in local NED."""

    home: NED
    max_leg_m: float
    ceiling_m: float
    radius_m: float | None = None


def check_bounds(steps: list[Step], bounds: Bounds) -> None:
    """Raise MissionError naming the first item out of bounds and the limit it breaks.

    The whole mission is refused, not the item: skipping one far item would join its
    neighbours by a leg nobody planned, and one item 50 km off says the upload is suspect."""
    home_down = bounds.home[2]
    last, last_name = bounds.home, "home"
    for step in steps:
        alt: float | None = None
        pos: NED | None = None
        if isinstance(step, Takeoff):
            alt = step.altitude_m
        elif isinstance(step, Waypoint):
            alt = home_down - step.position[2]
            pos = None if step.keep_horizontal else step.position
        elif isinstance(step, Land) and step.position is not None:
            pos = step.position
        if alt is not None and alt > bounds.ceiling_m + 1e-6:
            raise MissionError(f"item {step.seq} at {alt:.0f} m is above the "
                               f"{bounds.ceiling_m:g} m ceiling (planning.max_altitude_m)")
        if pos is None:
            continue
        leg = math.hypot(pos[0] - last[0], pos[1] - last[1])
        if leg > bounds.max_leg_m:
            raise MissionError(f"item {step.seq} is {leg:.0f} m from {last_name}, over "
                               f"mission.max_leg_m {bounds.max_leg_m:g} m")
        off = math.hypot(pos[0] - bounds.home[0], pos[1] - bounds.home[1])
        if bounds.radius_m is not None and off > bounds.radius_m:
            raise MissionError(f"item {step.seq} is {off:.0f} m from home, outside the "
                               f"{bounds.radius_m:g} m fence")
        last, last_name = pos, f"item {step.seq}"


def to_steps(items: tuple[MissionItem, ...] | list[MissionItem], frame: Frame) -> list[Step]:
    """Steps for every item after item 0 (ArduPilot's home).

    Raises MissionError unless the items are numbered 0, 1, 2...: with a seq missing or
    written twice, which item comes next (and which one the pilot is told about) is a guess.
    """
    for index, item in enumerate(items):
        if item.seq != index:
            raise MissionError(f"item {index} of {len(items)} has seq {item.seq} "
                               "(items are numbered 0, 1, 2...)")
    return [to_step(item, frame) for item in items[1:]]
