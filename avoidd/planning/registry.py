"""Planners by the name the config uses."""

from __future__ import annotations

from dataclasses import replace

from avoidd.planning.base import Planner
from avoidd.planning.settings import OMPL_PLANNERS, PLANNER_NAMES, PlannerSettings
from avoidd.planning.straight_line import StraightLinePlanner


def make_planner(name: str, settings: PlannerSettings | None = None) -> Planner:
    """The planner called `name`, tuned by `settings` (whose own `planner` is overridden).
    OMPL is imported only when an OMPL planner is asked for."""
    if name == StraightLinePlanner.name:
        return StraightLinePlanner()
    if name in OMPL_PLANNERS:
        from avoidd.planning.ompl_planner import OmplPlanner

        return OmplPlanner(replace(settings or PlannerSettings(), planner=name))
    raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNER_NAMES)}")
