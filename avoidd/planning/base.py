"""The planner interface: start, goal, map snapshot, deadline -> a path or a named failure.

Failures are types, so turning them into vehicle behaviour (hold, retry, tell the pilot)
happens in exactly one place, the sequencer, whatever planner produced them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

NED = tuple[float, float, float]


@dataclass(frozen=True)
class Path:
    """Waypoints in local NED metres, start first; straight segments between them."""

    points: tuple[NED, ...]


@dataclass(frozen=True)
class PlanningFailure:
    kind: str  # StartOccupied | GoalOccupied | NoPathFound | PlannerTimedOut
    detail: str = ""


START_OCCUPIED = "StartOccupied"
GOAL_OCCUPIED = "GoalOccupied"
NO_PATH_FOUND = "NoPathFound"
PLANNER_TIMED_OUT = "PlannerTimedOut"


class Planner(Protocol):
    name: str

    def plan(self, start: NED, goal: NED, world: object | None,
             deadline_s: float) -> Path | PlanningFailure:
        """Plan from `start` to `goal` against the map snapshot `world` before `deadline_s`."""
        ...
