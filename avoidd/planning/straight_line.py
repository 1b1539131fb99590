"""The straight-line planner: the path with no map, for flights without a camera in tests."""

from __future__ import annotations

from collections.abc import Callable

from avoidd.geometry import NED
from avoidd.planning.base import Path, PlanningFailure


class StraightLinePlanner:
    name = "straight_line"

    def plan(self, start: NED, goal: NED, world: object | None,
             budget_s: float) -> Path | PlanningFailure:
        return Path((start, goal), source="straight")

    def refine(self, path: Path, world: object | None, budget_s: float,
               stop: Callable[[], bool] | None = None) -> Path | None:
        return None
