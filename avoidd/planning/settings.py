"""What the OMPL planner is tuned by; the defaults follow the thesis setup."""

from __future__ import annotations

import math
from dataclasses import dataclass

OMPL_PLANNERS = ("informed_rrt_star", "rrt_connect", "aorrtc", "bit_star")
PLANNER_NAMES = (*OMPL_PLANNERS, "straight_line")


@dataclass(frozen=True)
class PlannerSettings:
    """`staged=False` is thesis mode: the configured planner alone gets the whole budget, with
    no straight-line shortcut and its raw path (no simplification or smoothing).

    Altitude limits are NED down values (`min_down_m` is the highest the vehicle may go);
    the fence is a circle of `fence_radius_m` around home (0, 0) north/east. None = no limit.
    """

    planner: str = "informed_rrt_star"
    range_m: float = 4.0
    rewire_factor: float = 1.5
    box_size_m: tuple[float, float, float] = (0.8, 0.8, 0.5)  # real size plus margin
    state_box_m: tuple[float, float, float] = (20.0, 20.0, 4.0)
    repair_radius_m: float = 1.5
    feasible_budget_s: float = 0.08
    refine_budget_s: float = 0.1
    check_step_m: float = 0.05  # at most half a voxel
    staged: bool = True
    min_down_m: float | None = None
    max_down_m: float | None = None
    fence_radius_m: float | None = None
    footprint: str = "oriented"  # or "disc" (see planning.footprint in config.yaml)
    margin_m: float = 0.1  # of box_size_m on each side

    def __post_init__(self) -> None:
        if self.planner not in PLANNER_NAMES:
            raise ValueError(f"unknown planner {self.planner!r}; known: {', '.join(PLANNER_NAMES)}")
        positive = {"range_m": self.range_m, "rewire_factor": self.rewire_factor,
                    "check_step_m": self.check_step_m, "repair_radius_m": self.repair_radius_m,
                    "feasible_budget_s": self.feasible_budget_s}
        positive.update({f"box_size_m[{i}]": v for i, v in enumerate(self.box_size_m)})
        positive.update({f"state_box_m[{i}]": v for i, v in enumerate(self.state_box_m)})
        for name, value in positive.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not self.refine_budget_s >= 0:  # 0: no refinement (thesis mode)
            raise ValueError(f"refine_budget_s must be >= 0, got {self.refine_budget_s}")
        if (self.min_down_m is not None and self.max_down_m is not None
                and self.min_down_m >= self.max_down_m):
            raise ValueError("min_down_m must be above (less than) max_down_m")
        if self.footprint not in ("oriented", "disc"):
            raise ValueError(f"unknown footprint {self.footprint!r}; known: oriented, disc")
        if self.fence_radius_m is not None and not self.fence_radius_m > 0:
            raise ValueError("fence_radius_m must be > 0")

    @property
    def half_extents_yawfree(self) -> tuple[float, float, float]:
        """Half extents of a box holding the drone box at every yaw: the drone turns to face
        along the path, so the planner checks the box all its headings sweep."""
        bx, by, bz = self.box_size_m
        r = math.hypot(bx, by) / 2
        return (r, r, bz / 2)
