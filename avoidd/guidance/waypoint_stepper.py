"""The thesis's guidance: the path's waypoints one at a time, as position-only targets.

Kept to compare against the smooth follower: the autopilot's own position controller flies
each leg (and turns the vehicle), and the next waypoint goes out only once the vehicle is
within `accept_m` of the current one, so the vehicle slows down at every waypoint.
"""

from __future__ import annotations

import math

from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import NED, Path

_YAW_HOLD_M = 0.5  # this close (horizontally) to the waypoint its bearing is noise


class WaypointStepper:
    def __init__(self, path: Path, accept_m: float = 0.15, yaw_rad: float | None = None) -> None:
        """The path's first point is where the vehicle was when it was planned, so it is not
        sent: going back to it would pull a moving vehicle backwards."""
        self.path = path
        self.accept_m = accept_m
        self.length_m = path.length_m
        self._targets = path.points[1:] or path.points[:1]
        self._i = 0
        self._done = False
        self._yaw = yaw_rad
        self._here: NED = path.points[0]

    @property
    def target(self) -> NED:
        """The waypoint being sent."""
        return self._targets[self._i]

    @property
    def done(self) -> bool:
        return self._done

    @property
    def remaining_m(self) -> float:
        """From the vehicle to the current waypoint, then along the rest of the path."""
        if self._done:
            return 0.0
        rest = self._targets[self._i:]
        return math.dist(self._here, rest[0]) + sum(
            math.dist(a, b) for a, b in zip(rest, rest[1:]))

    def set_speed(self, speed_m_s: float) -> None:
        """The autopilot's own speed limits apply (WPNAV_SPEED)."""

    def set_free_limit(self, s_m: float) -> None:
        """The thesis's method does not slow for unseen space."""

    def step(self, vehicle_ned: NED, dt_s: float,
             vehicle_velocity: NED | None = None) -> Setpoint:
        """The next waypoint once within `accept_m`; the vehicle's velocity is not used."""
        self._here = vehicle_ned
        while not self._done and math.dist(vehicle_ned, self.target) <= self.accept_m:
            if self._i + 1 < len(self._targets):
                self._i += 1
            else:
                self._done = True
        target = self.target
        dn, de = target[0] - vehicle_ned[0], target[1] - vehicle_ned[1]
        if math.hypot(dn, de) > _YAW_HOLD_M:
            self._yaw = math.atan2(de, dn)
        return Setpoint(target, None, self._yaw)
