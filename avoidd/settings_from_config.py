"""The config tree turned into the settings objects the modules take: the one place where
they are derived.

The defaults live in avoidd/config.py only; the modules' settings classes have none of
their own, so a value reaches a module from the YAML file or its config default, never from
a second declaration that could drift from it.
"""

from __future__ import annotations

import math
import time

from avoidd.config import CameraConfig, Config, ConfigError, LinkConfig
from avoidd.geometry import Pose, camera_mount
from avoidd.mapping.settings import MapSettings
from avoidd.mavlink.session import SessionSettings
from avoidd.mavlink.signing import KeyFileError, SigningSettings, read_key_file, timestamp_of
from avoidd.mission.settings import SequencerSettings
from avoidd.planning.compute import WallMeter
from avoidd.planning.registry import make_planner, planner_kind
from avoidd.planning.replanner import NEAR_MARGIN_M, Replanner, ReplanSettings
from avoidd.planning.settings import PlannerSettings
from avoidd.safety.health import HealthLimits
from avoidd.sensing.filters import FilterSettings
from avoidd.sensing.frame import Intrinsics
from avoidd.sensing.obstacle_distance import SectorSettings
from avoidd.view.composer import ViewSettings

KEY_FILE_FIELD = "link.signing_key_file"
THESIS_MAP_RATE_HZ = 2.0
# Nearest the airframe's half extent comes to nothing, whatever the box and its margin.
_AIRFRAME_HALF_MIN_M = 0.01


def signing_from_config(link: LinkConfig, unix_s: float | None = None) -> SigningSettings | None:
    """The session's signing settings, or None when no key file is configured.

    It reads the key file and, unless `unix_s` is given, the wall clock, for the first
    signing timestamp only: call it once, at start-up."""
    if not link.signing_key_file:
        return None
    try:
        key = read_key_file(link.signing_key_file)
    except KeyFileError as err:
        raise ConfigError(f"{link.signing_key_file}: {err}", key=KEY_FILE_FIELD) from err
    wall_s = time.time() if unix_s is None else unix_s
    return SigningSettings(key, accept_unsigned=link.accept_unsigned,
                           start_timestamp=timestamp_of(wall_s))


def session_settings(config: Config, unix_s: float | None = None) -> SessionSettings:
    """The MAVLink session's settings; reads the signing key file (see signing_from_config)."""
    link, mission = config.link, config.mission
    return SessionSettings(
        system_id=link.system_id,
        component_id=link.component_id,
        autopilot_system_id=link.autopilot_system_id,
        autopilot_component_id=link.autopilot_component_id,
        heartbeat_timeout_s=link.heartbeat_timeout_s,
        pose_rate_hz=link.pose_rate_hz,
        attitude_rate_hz=link.attitude_rate_hz,
        command_timeout_s=link.command_timeout_s,
        command_retries=link.command_retries,
        mission_refresh_s=mission.refresh_interval_s,
        mission_item_timeout_s=mission.item_timeout_s,
        mission_item_retries=mission.item_retries,
        gcs_system_ids=link.gcs_system_ids,
        signing=signing_from_config(link, unix_s),
    )


def sequencer_settings(config: Config) -> SequencerSettings:
    g = config.guidance
    return SequencerSettings(
        start_on_auto=config.mission.start_on_auto,
        acceptance_radius_m=config.mission.acceptance_radius_m,
        cruise_speed_m_s=g.cruise_speed_m_s,
        max_speed_m_s=g.max_speed_m_s,
        max_accel_m_s2=g.max_accel_m_s2,
        takeoff_alt_tolerance_m=g.takeoff_alt_tolerance_m,
        mode=g.mode,
        yaw_rate_deg_s=g.yaw_rate_deg_s,
        max_lead_m=g.max_lead_m,
        latency_budget_m=g.latency_budget_m,
        map_budget_m=g.map_budget_m,
        thesis_accept_m=g.thesis_accept_m,
        retry_s=config.planning.retry_s,
        target=g.target,
        velocity_gain=g.velocity_gain,
        max_detour=config.planning.max_detour,
        no_progress_s=config.planning.no_progress_s,
        max_leg_m=config.mission.max_leg_m,
        ceiling_m=config.planning.max_altitude_m,
        fence_radius_m=config.planning.fence_radius_m or None,
        camera_reach_m=camera_reach_m(config),
    )


def camera_reach_m(config: Config) -> float:
    """The farthest ahead a stop may end (SequencerSettings.camera_reach_m): the camera's
    range less the drone box's radius at any yaw and the margin the planner keeps beyond
    a stopping distance (NEAR_MARGIN_M). None of it without a camera or a planner that
    needs a map: nothing is seen then, and nothing avoided."""
    if not camera_expected(config):
        return math.inf
    radius = planner_settings(config).half_extents_yawfree[0]
    return max(config.perception.max_depth_m - radius - NEAR_MARGIN_M, 0.0)


def health_limits(config: Config) -> HealthLimits:
    """The `safety` section, with the link timeout the MAVLink session already uses."""
    s = config.safety
    return HealthLimits(camera_timeout_s=s.camera_timeout_s, camera_frozen_s=s.camera_frozen_s,
                        pose_timeout_s=s.pose_timeout_s, map_timeout_s=s.map_timeout_s,
                        planner_timeout_s=s.planner_timeout_s,
                        link_timeout_s=config.link.heartbeat_timeout_s,
                        pose_settle_s=s.pose_settle_s, hold_kind=s.hold_kind)


def camera_expected(config: Config) -> bool:
    """Camera and map checks apply only when frames come and the planner reads the map."""
    return config.camera.source != "none" and planner_kind(config.planning.planner).needs_map


def planner_expected(config: Config) -> bool:
    """Whether a planner process runs (and so is watched): some planners plan inline."""
    return planner_kind(config.planning.planner).own_process


def thesis_mode(config: Config) -> bool:
    return config.guidance.mode == "thesis"


def airframe_half_m(config: Config) -> tuple[float, float, float]:
    """Half extents of the airframe: the drone box less its margin on every side."""
    p = config.planning
    return tuple(max(_AIRFRAME_HALF_MIN_M, size / 2 - p.margin_m)  # type: ignore[return-value]
                 for size in (p.box_x_m, p.box_y_m, p.box_z_m))


def map_report_rate_hz(config: Config) -> float:
    """Map updates per second the planner sees: the thesis's method ran at 2 Hz at most."""
    rate = config.map.snapshot_rate_hz
    return min(rate, THESIS_MAP_RATE_HZ) if thesis_mode(config) else rate


def planner_settings(config: Config) -> PlannerSettings:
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
    p, g = config.planning, config.guidance
    settings = planner_settings(config)
    return ReplanSettings(
        planner=settings,
        lookahead_m=p.lookahead_m,
        stray_m=p.stray_m,
        max_accel_m_s2=g.max_accel_m_s2,
        cruise_speed_m_s=g.cruise_speed_m_s,
        airframe_half_m=airframe_half_m(config),
        # The feasible stage has its own budget; the rest is the fallback's, for the rare
        # scene where RRTConnect finds nothing quickly.
        plan_budget_s=settings.feasible_budget_s + settings.refine_budget_s,
        predict_movers=p.predict_movers,
        mover_speed_m_s=p.mover_speed_m_s,
    )


def make_replanner(config: Config, meter: WallMeter | None = None) -> Replanner:
    """The Replanner the config asks for (an OMPL planner imports OMPL: call it where
    planning runs); `meter` as for Replanner."""
    settings = replan_settings(config)
    kind = planner_kind(config.planning.planner)
    return Replanner(settings, make_planner(kind.name, settings.planner),
                     needs_map=kind.needs_map, meter=meter)


def intrinsics(camera: CameraConfig) -> Intrinsics:
    return Intrinsics(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                      camera.depth_scale_m)


def mount(camera: CameraConfig) -> Pose:
    """Camera -> body from the mount_* keys."""
    return camera_mount((camera.mount_x_m, camera.mount_y_m, camera.mount_z_m),
                        camera.mount_roll_deg, camera.mount_pitch_deg, camera.mount_yaw_deg)


def filter_settings(config: Config) -> FilterSettings:
    p = config.perception
    return FilterSettings(
        min_depth_m=p.min_depth_m, max_depth_m=p.max_depth_m, median_ksize=p.median_ksize,
        flying_pixel_m=p.flying_pixel_m, decimation=p.decimation,
        voxel_m=config.map.resolution_m, min_points_per_voxel=p.min_points_per_voxel,
        airframe_box_m=(p.airframe_half_x_m, p.airframe_half_y_m, p.airframe_half_z_m),
        ground_clearance_m=p.ground_clearance_m,
        no_return_free_m=p.no_return_free_m,
        carve_radius_m=config.map.max_range_m + config.map.resolution_m,
    )


def map_settings(config: Config) -> MapSettings:
    """The map section, plus the box marked free around the vehicle: the airframe over any
    yaw, grown by a voxel and a half, which covers what the planner checks to be seen free
    around its start."""
    m = config.map
    hx, hy, hz = airframe_half_m(config)
    r = math.hypot(hx, hy) + 1.5 * m.resolution_m
    return MapSettings(resolution_m=m.resolution_m, prob_hit=m.prob_hit,
                       prob_miss=m.prob_miss, clamping_min=m.clamping_min,
                       clamping_max=m.clamping_max, max_range_m=m.max_range_m,
                       window_m=(m.window_x_m, m.window_y_m, m.window_z_m),
                       dynamic_clear_s=m.dynamic_clear_s,
                       vehicle_clear_half_m=(r, r, hz + 1.5 * m.resolution_m))


def sector_settings(config: Config) -> SectorSettings:
    p, b = config.perception, config.backstop
    return SectorSettings(
        band_half_height_m=b.band_half_height_m, min_depth_m=p.min_depth_m,
        max_range_m=b.max_range_m,
        airframe_box_m=(p.airframe_half_x_m, p.airframe_half_y_m, p.airframe_half_z_m),
        ground_clearance_m=p.ground_clearance_m,
    )


def view_settings(config: Config) -> ViewSettings:
    """The live view's rate and bandwidth cap (avoidd.view.composer)."""
    return ViewSettings(rate_hz=config.view.rate_hz, max_kbit_s=config.view.max_kbit_s)
