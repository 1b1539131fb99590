"""The straight-line planner: the path with no map, used until perception is in the loop."""

from __future__ import annotations

from avoidd.planning.base import NED, Path, PlanningFailure


class StraightLinePlanner:
    name = "straight_line"

    def plan(self, start: NED, goal: NED, world: object | None,
             deadline_s: float) -> Path | PlanningFailure:
        return Path((start, goal))
