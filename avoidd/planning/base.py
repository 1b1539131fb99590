"""The planner interface: start, goal, collision world, time budget -> a path or a named failure.

A failure's kind is a `FailureKind`, whatever planner produced it; what it does to the
vehicle (hold, retry, tell the pilot) is decided by the leg's flight
(avoidd.mission.leg_flight, `LegFlight._on_planning_failure`). Planning is
anytime: `plan` returns the first safe path fast, `refine` may shorten it afterwards, so a
replan never waits for an optimiser.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Protocol

from avoidd.geometry import NED

if TYPE_CHECKING:
    from avoidd.planning.collision import CollisionWorld



@dataclass(frozen=True)
class Path:
    """Waypoints in local NED metres, start first; straight segments between them.

    `source` names the stage that produced it (straight, rrt_connect, informed_rrt_star...);
    `goal` is where it ends, which differs from the requested goal when the goal was repaired
    (inside an obstacle) or cut to an intermediate goal (beyond the state box)."""

    points: tuple[NED, ...]
    source: str = ""
    compute_ms: float = 0.0
    # Planned for the disc the box sweeps at any yaw (where the box facing its way found no
    # path): re-checked the same way, else every map would call it blocked.
    yaw_free: bool = False

    @property
    def length_m(self) -> float:
        return sum(math.dist(a, b) for a, b in zip(self.points, self.points[1:]))

    @property
    def goal(self) -> NED:
        return self.points[-1]


class FailureKind(Enum):
    """Why a planner returned no path; the value is the name the pilot reads."""

    START_OCCUPIED = "StartOccupied"
    GOAL_OCCUPIED = "GoalOccupied"
    NO_PATH_FOUND = "NoPathFound"
    PLANNER_TIMED_OUT = "PlannerTimedOut"


@dataclass(frozen=True)
class PlanningFailure:
    kind: FailureKind
    detail: str = ""


class Planner(Protocol):
    name: str

    def plan(self, start: NED, goal: NED, world: CollisionWorld | None,
             budget_s: float) -> Path | PlanningFailure:
        """A safe path from `start` to `goal` in `world` within `budget_s` of wall time."""
        ...

    def refine(self, path: Path, world: CollisionWorld | None, budget_s: float,
               stop: Callable[[], bool] | None = None) -> Path | None:
        """A shorter safe path with the same ends, or None when none was found in time.
        `stop()` true ends it early (new input waits: latency comes first)."""
        ...
