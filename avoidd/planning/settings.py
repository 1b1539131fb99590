"""What the planner is tuned by: built from the config by avoidd.settings_from_config (the
config declares the defaults and checks the ranges; nothing here repeats them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

# OMPL's planners by the config's names for them (the registry adds the others).
OMPL_PLANNERS = ("informed_rrt_star", "rrt_connect", "aorrtc", "bit_star")


@dataclass(frozen=True)
class PlannerSettings:
    """`staged=False` is thesis mode: the configured planner alone gets the whole budget, with
    no straight-line shortcut and its raw path (no simplification or smoothing).

    Altitude limits are NED down values (`min_down_m` is the highest the vehicle may go);
    the fence is a circle of `fence_radius_m` around home (0, 0) north/east. None = no limit.
    """

    planner: str
    range_m: float
    rewire_factor: float
    box_size_m: tuple[float, float, float]  # real size plus margin
    state_box_m: tuple[float, float, float]
    repair_radius_m: float
    feasible_budget_s: float
    refine_budget_s: float  # 0: no refinement (thesis mode)
    check_step_m: float  # at most half a voxel
    staged: bool
    min_down_m: float | None
    max_down_m: float | None
    fence_radius_m: float | None
    footprint: str  # "oriented" or "disc" (see planning.footprint in config.yaml)
    margin_m: float  # of box_size_m on each side

    @property
    def half_extents_yawfree(self) -> tuple[float, float, float]:
        """Half extents of a box holding the drone box at every yaw: the drone turns to face
        along the path, so the planner checks the box all its headings sweep."""
        bx, by, bz = self.box_size_m
        r = math.hypot(bx, by) / 2
        return (r, r, bz / 2)
