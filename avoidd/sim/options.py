"""Simulator configuration: one frozen value, validated once, units in every name."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from avoidd.geo import GeoPoint


class SimOptionsError(ValueError):
    """A SimOptions field has a bad value; `field` names it so a CLI can name its option."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class SimOptions:
    """How the simulated Copter behaves; defaults mirror ArduPilot Copter 4.x parameters."""

    home: GeoPoint = GeoPoint(45.0628, 7.6590, 240.0)  # EKF origin == home at start (Turin)
    ekf_ready_s: float = 5.0  # arming refused ("PreArm: Need Position Estimate") before this
    position_noise_m: float = 0.0  # std dev of Gaussian noise on the reported (GPS) position
    wind_speed_m_s: float = 0.0
    wind_from_deg: float = 0.0  # meteorological: the direction the wind blows FROM
    gust_m_s: float = 0.0  # std dev of the random gust speed added to the steady wind
    max_speed_xy_m_s: float = 5.0  # WPNAV_SPEED
    max_speed_up_m_s: float = 2.5  # WPNAV_SPEED_UP
    max_speed_down_m_s: float = 1.5  # WPNAV_SPEED_DN
    max_accel_m_s2: float = 3.0
    max_jerk_m_s3: float = 10.0
    land_speed_m_s: float = 0.7  # LAND_SPEED
    rtl_alt_m: float = 15.0  # RTL_ALT
    guid_timeout_s: float = 3.0  # GUID_TIMEOUT
    disarm_delay_s: float = 10.0  # DISARM_DELAY: auto-disarm after this long landed
    physics_rate_hz: float = 200.0
    track_rate_hz: float = 10.0
    seed: int = 0
    # Simple avoidance from the companion's OBSTACLE_DISTANCE (avoidd.sim.proximity says what
    # is modelled): AVOID_ENABLE with bit 1 (UseProximitySensor) and PRX1_TYPE = 2 (MAVLink).
    avoid_enable: bool = False
    # AVOID_MARGIN. ArduPilot's default, 2 m, would stall every corridor our planner flies
    # (about 0.2 m from the airframe, 0.5 m from the body origin, past box edges). It must
    # exceed 0.6 m, ArduPilot's nearest boundary point, or a nearer obstacle is crept into;
    # 0.7 m stops the airframe (0.3 m half width) about 0.4 m short of what is ahead.
    avoid_margin_m: float = 0.7
    proximity_filter_hz: float = 0.25  # PRX_FILT: low-pass on each proximity face; 0 = off
    # Not ArduPilot: also limit GUIDED position (+ velocity) targets, which Copter leaves
    # alone, to see what the backstop would do if they were limited.
    avoid_position_targets: bool = False
    # MAVLink 2 signing key (32 bytes), as set with SETUP_SIGNING: every link signs what it
    # sends and drops unsigned frames but RADIO_STATUS, as ArduPilot's non-USB ports do.
    signing_key: bytes | None = field(default=None, repr=False)
    # As SITL with copter.parm: every stream rate 0, so only HEARTBEAT is sent until a link
    # asks (SET_MESSAGE_INTERVAL). Off by default: the other tools expect streams at once.
    streams_on_request: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise SimOptionsError(f.name, f"must be a finite number, got {value!r}")
        positive = (
            "max_speed_xy_m_s", "max_speed_up_m_s", "max_speed_down_m_s", "max_accel_m_s2",
            "max_jerk_m_s3", "land_speed_m_s", "guid_timeout_s", "physics_rate_hz",
            "track_rate_hz",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise SimOptionsError(name, f"must be > 0, got {getattr(self, name)!r}")
        non_negative = (
            "ekf_ready_s", "position_noise_m", "wind_speed_m_s", "gust_m_s", "rtl_alt_m",
            "disarm_delay_s", "avoid_margin_m", "proximity_filter_hz",
        )
        for name in non_negative:
            if getattr(self, name) < 0:
                raise SimOptionsError(name, f"must be >= 0, got {getattr(self, name)!r}")
        if self.track_rate_hz > self.physics_rate_hz:
            raise SimOptionsError("track_rate_hz", "must not exceed physics_rate_hz")
        if not -90.0 <= self.home.lat_deg <= 90.0:
            raise SimOptionsError("home", f"latitude {self.home.lat_deg} outside [-90, 90]")
        if not -180.0 <= self.home.lon_deg <= 180.0:
            raise SimOptionsError("home", f"longitude {self.home.lon_deg} outside [-180, 180]")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise SimOptionsError("seed", f"must be a non-negative integer, got {self.seed!r}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise SimOptionsError("signing_key", f"must be 32 bytes, got {len(self.signing_key)}")
