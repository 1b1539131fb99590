"""Planners by the name the config uses, each with what it needs to run.

This is the one list of planners: the config's `planning.planner` choices are its names, and
what a planner needs (the map, a process of its own) is asked of it here, never by comparing
names elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from avoidd.planning.base import Planner
from avoidd.planning.settings import OMPL_PLANNERS, PlannerSettings
from avoidd.planning.straight_line import StraightLinePlanner


@dataclass(frozen=True)
class PlannerKind:
    name: str
    # It plans against the map: without frames (or a map) it finds no path.
    needs_map: bool
    # It runs in the planner process: OMPL's solve holds the GIL for its whole budget.
    own_process: bool
    make: Callable[[PlannerSettings], Planner]


def _ompl(settings: PlannerSettings) -> Planner:
    from avoidd.planning.ompl_planner import OmplPlanner  # OMPL loads only where it plans

    return OmplPlanner(settings)


def _straight_line(settings: PlannerSettings) -> Planner:
    return StraightLinePlanner()


PLANNERS: Mapping[str, PlannerKind] = MappingProxyType({
    **{name: PlannerKind(name, needs_map=True, own_process=True, make=_ompl)
       for name in OMPL_PLANNERS},
    StraightLinePlanner.name: PlannerKind(StraightLinePlanner.name, needs_map=False,
                                          own_process=False, make=_straight_line),
})


def planner_kind(name: str) -> PlannerKind:
    try:
        return PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}") from None


def make_planner(name: str, settings: PlannerSettings) -> Planner:
    """The planner called `name`, tuned by `settings` (whose own `planner` is overridden)."""
    return planner_kind(name).make(replace(settings, planner=name))
