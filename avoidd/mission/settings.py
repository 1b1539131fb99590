"""How the mission is flown: the settings the step machine (avoidd.mission.sequencer) and
the flight of each leg (avoidd.mission.leg_flight) share, filled from the config by
avoidd.settings_from_config."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SequencerSettings:
    start_on_auto: bool = False
    acceptance_radius_m: float = 0.3
    cruise_speed_m_s: float = 3.0
    max_speed_m_s: float = 8.0
    max_accel_m_s2: float = 2.0
    takeoff_alt_tolerance_m: float = 0.3
    mode: str = "smooth"  # smooth | thesis
    yaw_rate_deg_s: float = 90.0
    max_lead_m: float = 2.0
    # The reference is never faster along the path than the vehicle by more than this, so a
    # dead daemon's last target, flown on for GUID_TIMEOUT, does not speed the vehicle up
    # (avoidd.guidance.path_follower); inf = no limit.
    speed_excess_m_s: float = 0.5
    latency_budget_m: float = 0.3  # metres flown per link round trip at most; 0 = no cap
    map_budget_m: float = 1.5  # metres flown blind between maps at most (map_cap); 0 = no cap
    # The farthest ahead the camera can have seen free, less the drone box and the near
    # radius' margin: every stop must fit in it (map_cap.range_speed_cap); inf = no cap.
    camera_reach_m: float = math.inf
    thesis_accept_m: float = 0.15
    retry_s: float = 1.0
    target: str = "position_velocity"  # position_velocity | velocity
    velocity_gain: float = 1.0  # 1/s, for target "velocity"
    max_detour: float = 4.0  # the leash: see avoidd.mission.leash
    no_progress_s: float = 30.0
    max_leg_m: float = 300.0  # a mission with a longer leg is refused
    ceiling_m: float = 30.0  # above home: planning.max_altitude_m; a mission above is refused
    fence_radius_m: float | None = None  # around home; bounds every setpoint too
