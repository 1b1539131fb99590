"""The planning parts of the config, turned into the settings objects the modules take.

Light to import (the perception worker asks it for the map rate); OMPL loads only where a
Replanner is made."""

from __future__ import annotations

from typing import TYPE_CHECKING

from avoidd.config import Config

if TYPE_CHECKING:
    from avoidd.planning.compute import WallMeter
    from avoidd.planning.replanner import Replanner, ReplanSettings
    from avoidd.planning.settings import PlannerSettings

THESIS_MAP_RATE_HZ = 2.0


def airframe_half_m(config: Config) -> tuple[float, float, float]:
    """Half extents of the airframe: the drone box less its margin on every side."""
    p = config.planning
    return tuple(max(0.01, size / 2 - p.margin_m)  # type: ignore[return-value]
                 for size in (p.box_x_m, p.box_y_m, p.box_z_m))


def thesis_mode(config: Config) -> bool:
    return config.guidance.mode == "thesis"


def map_report_rate_hz(config: Config) -> float:
    """Map updates per second the planner sees: the thesis's method ran at 2 Hz at most."""
    rate = config.map.snapshot_rate_hz
    return min(rate, THESIS_MAP_RATE_HZ) if thesis_mode(config) else rate


def planner_settings(config: Config) -> PlannerSettings:
    from avoidd.planning.settings import PlannerSettings

    p = config.planning
    thesis = thesis_mode(config)
    # Altitudes are above home, and the EKF origin is taken to be home (ArduPilot sets it
    # where the vehicle first got its position, normally on the pad).
    return PlannerSettings(
        planner=p.planner,
        range_m=p.range_m,
        rewire_factor=p.rewire_factor,
        box_size_m=(p.box_x_m, p.box_y_m, p.box_z_m),
        state_box_m=(p.state_box_x_m, p.state_box_y_m, p.state_box_z_m),
        repair_radius_m=p.repair_radius_m,
        feasible_budget_s=p.thesis_solve_s if thesis else p.feasible_budget_s,
        refine_budget_s=0.0 if thesis else p.refine_budget_s,
        check_step_m=min(0.05, config.map.resolution_m / 2),
        staged=not thesis,
        min_down_m=-p.max_altitude_m,
        max_down_m=-p.min_altitude_m,
        fence_radius_m=p.fence_radius_m or None,
        # Thesis mode steps waypoint to waypoint and yaws at each on the spot: its box may
        # take any yaw anywhere, as the thesis's did.
        footprint="disc" if thesis else p.footprint,
        margin_m=p.margin_m,
    )


def replan_settings(config: Config) -> ReplanSettings:
    from avoidd.planning.replanner import ReplanSettings

    p, g = config.planning, config.guidance
    settings = planner_settings(config)
    airframe = airframe_half_m(config)
    return ReplanSettings(
        planner=settings,
        lookahead_m=p.lookahead_m,
        stray_m=p.stray_m,
        max_accel_m_s2=g.max_accel_m_s2,
        cruise_speed_m_s=g.cruise_speed_m_s,
        airframe_half_m=airframe,
        # The feasible stage has its own budget; the rest is the fallback's, for the rare
        # scene where RRTConnect finds nothing quickly.
        plan_budget_s=settings.feasible_budget_s + (0.0 if thesis_mode(config)
                                                    else p.refine_budget_s),
        predict_movers=p.predict_movers,
        mover_speed_m_s=p.mover_speed_m_s,
    )


def make_replanner(config: Config, meter: WallMeter | None = None) -> Replanner:
    """The Replanner the config asks for (imports OMPL: call it where planning runs);
    `meter` as for Replanner."""
    from avoidd.planning.ompl_log import route_ompl_log
    from avoidd.planning.registry import make_planner
    from avoidd.planning.replanner import Replanner

    route_ompl_log()
    settings = replan_settings(config)
    planner = make_planner(config.planning.planner, settings.planner)
    return Replanner(settings, planner, needs_map=config.planning.planner != "straight_line",
                     meter=meter)
