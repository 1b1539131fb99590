"""The frame the mission-step tests fly in, and items placed in it by metres: the step tests
and the mission fuzz build the same items, and an item's degE7 must match this one origin."""

from __future__ import annotations

from avoidd.geo import GeoPoint, ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.steps import Frame

ORIGIN = GeoPoint(45.0, 7.6, 240.0)
HOME = ned_to_geo(ORIGIN, 3.0, -2.0, -1.0)  # home 1 m above the EKF origin
FRAME = Frame(ORIGIN, HOME)
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def item_at(north: float, east: float, alt: float, seq: int = 1, frame: int = REL,
            command: int = mavlink.MAV_CMD_NAV_WAYPOINT, **params: float) -> MissionItem:
    """An item `north` and `east` metres from ORIGIN at `alt` (as `frame` reads z), since a
    test thinks in metres where the item carries degE7."""
    geo = ned_to_geo(ORIGIN, north, east, 0.0)
    return MissionItem(seq=seq, frame=frame, command=command, x=round(geo.lat_deg * 1e7),
                       y=round(geo.lon_deg * 1e7), z=alt, **params)
