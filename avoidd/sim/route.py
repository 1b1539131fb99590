"""The straight-segment route a mission describes, for judging what was flown against it."""

from __future__ import annotations

from avoidd.geo import GeoPoint
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.steps import NED, Frame, Land, Takeoff, Waypoint, to_steps


def mission_route(items: list[MissionItem], home: GeoPoint) -> list[NED]:
    """Points in NED from home, ground to ground: home, take-off top, waypoints, touchdown.

    The simulator's EKF origin is its home, so `home` is also the NED origin here.
    """
    points: list[NED] = [(0.0, 0.0, 0.0)]
    for step in to_steps(items, Frame(home, home)):
        last = points[-1]
        if isinstance(step, Takeoff):
            points.append((last[0], last[1], -step.altitude_m))
        elif isinstance(step, Waypoint):
            n, e, d = step.position
            points.append((last[0], last[1], d) if step.keep_horizontal else (n, e, d))
        elif isinstance(step, Land):
            n, e = (last[0], last[1]) if step.position is None else step.position[:2]
            if (n, e) != last[:2]:
                points.append((n, e, last[2]))
            points.append((n, e, 0.0))
    return points
