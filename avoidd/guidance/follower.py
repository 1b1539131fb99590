"""What the sequencer holds for a leg: either guidance, behind one interface."""

from __future__ import annotations

from typing import Protocol

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.guidance.waypoint_stepper import WaypointStepper
from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import NED, Path

FOLLOWER_MODES = ("smooth", "thesis")


class Follower(Protocol):
    path: Path
    length_m: float

    @property
    def done(self) -> bool: ...

    @property
    def remaining_m(self) -> float: ...

    def step(self, vehicle_ned: NED, dt_s: float,
             vehicle_velocity: NED | None = None) -> Setpoint: ...

    def set_speed(self, speed_m_s: float) -> None: ...

    def set_free_limit(self, s_m: float) -> None:
        """Space along the path is known free up to arc length `s_m` (inf: all of it)."""
        ...


def make_follower(path: Path, mode: str, limits: FollowerLimits, yaw_rad: float | None,
                  velocity_ned: NED, start_near: NED | None = None,
                  accept_m: float = 0.15) -> Follower:
    """"smooth": the reference with a speed profile (`PathFollower`); "thesis": waypoint by
    waypoint, position only, next once within `accept_m` (`WaypointStepper`), which ignores
    the limits and the motion."""
    if mode == "smooth":
        return PathFollower(path, limits, yaw_rad, velocity_ned, start_near)
    if mode == "thesis":
        return WaypointStepper(path, accept_m, yaw_rad)
    raise ValueError(f"unknown follower mode {mode!r}, expected one of {FOLLOWER_MODES}")
