"""Planners by the name the config uses."""

from __future__ import annotations

from avoidd.planning.base import Planner
from avoidd.planning.straight_line import StraightLinePlanner

PLANNERS: dict[str, type] = {StraightLinePlanner.name: StraightLinePlanner}


def make_planner(name: str) -> Planner:
    try:
        return PLANNERS[name]()
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}") from None
