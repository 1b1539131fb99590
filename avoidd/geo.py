"""Geodetic <-> local NED conversion, flat-earth about an origin as ArduPilot's Location does.

Over the few hundred metres a mission spans this is accurate to millimetres, and using the
same approximation as the autopilot keeps our NED targets where ArduPilot puts its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# ArduPilot's LOCATION_SCALING_FACTOR: metres per 1e-7 degree of latitude.
_M_PER_DEG = 0.011131884502145034 * 1e7


@dataclass(frozen=True)
class GeoPoint:
    """WGS84 latitude/longitude in degrees and altitude in metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def _lon_scale(lat_deg: float) -> float:
    return max(math.cos(math.radians(lat_deg)), 0.01)


def geo_to_ned(origin: GeoPoint, point: GeoPoint) -> tuple[float, float, float]:
    """North, east, down in metres of `point` from `origin`."""
    north = (point.lat_deg - origin.lat_deg) * _M_PER_DEG
    east = (point.lon_deg - origin.lon_deg) * _M_PER_DEG * _lon_scale(origin.lat_deg)
    return north, east, origin.alt_m - point.alt_m


def ned_to_geo(origin: GeoPoint, north: float, east: float, down: float) -> GeoPoint:
    """The geodetic point `north`, `east`, `down` metres from `origin`."""
    lat = origin.lat_deg + north / _M_PER_DEG
    lon = origin.lon_deg + east / (_M_PER_DEG * _lon_scale(origin.lat_deg))
    return GeoPoint(lat, lon, origin.alt_m - down)
