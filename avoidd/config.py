"""Typed, frozen configuration, loaded once at start-up from one YAML file.

Every setting is declared once, as a dataclass field whose metadata carries its range or
choices; one generic validator reads that metadata. Unlike hypercorn's `from_mapping`, a
misspelt key is an error that names the key (and suggests the closest one), because a
silently ignored `setpoint_rate_hz` typo would fly the vehicle on a default nobody chose.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
import stat
import sys
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any, ClassVar

import yaml

from avoidd.errors import AvoiddError
from avoidd.mavlink.link_url import LinkUrl, parse_link_url
from avoidd.planning.registry import PLANNERS

__all__ = [
    "BackstopConfig",
    "CameraConfig",
    "Config",
    "MapConfig",
    "PerceptionConfig",
    "ConfigError",
    "GCS_TUNABLE",
    "GcsConfig",
    "GuidanceConfig",
    "LinkConfig",
    "LoggingConfig",
    "MissionConfig",
    "PlanningConfig",
    "RecordingConfig",
    "SafetyConfig",
    "ViewConfig",
    "config_from_mapping",
    "default_config",
    "load_config",
]


class ConfigError(AvoiddError):
    """A configuration problem, worded for the operator: `source: key.path: problem`."""

    def __init__(self, problem: str, *, key: str | None = None, source: str | None = None):
        self.problem = problem
        self.key = key
        self.source = source
        super().__init__(": ".join(part for part in (source, key, problem) if part))

    def with_source(self, source: str) -> ConfigError:
        return ConfigError(self.problem, key=self.key, source=source)


@dataclass(frozen=True)
class _Rule:
    """Declarative constraints of one setting; the field's type annotation gives its type."""

    doc: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], object] | None = None
    at_most: str | None = None  # name of a sibling field this value must not exceed
    below: str | None = None  # name of a sibling field this value must be less than


def _setting(
    default: Any,
    doc: str,
    *,
    min: float | None = None,
    max: float | None = None,
    choices: tuple[str, ...] | None = None,
    check: Callable[[Any], object] | None = None,
    at_most: str | None = None,
    below: str | None = None,
) -> Any:
    rule = _Rule(doc=doc, min=min, max=max, choices=choices, check=check, at_most=at_most,
                 below=below)
    return field(default=default, metadata={"rule": rule})


@dataclass(frozen=True)
class _Section:
    """Base of every section: validates (and int->float coerces) fields on construction,
    so `dataclasses.replace(...)` in code and tests is checked exactly like the YAML file."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        types = _field_types(type(self))
        for f in fields(self):
            value = getattr(self, f.name)
            checked = _check_value(
                f"{self.SECTION}.{f.name}", value, types[f.name], f.metadata["rule"]
            )
            if checked is not value:
                object.__setattr__(self, f.name, checked)
        for f in fields(self):
            limit_name = f.metadata["rule"].at_most
            if limit_name is not None and getattr(self, f.name) > getattr(self, limit_name):
                raise ConfigError(
                    f"{show_value(getattr(self, f.name))} exceeds {self.SECTION}.{limit_name} "
                    f"({show_value(getattr(self, limit_name))})",
                    key=f"{self.SECTION}.{f.name}",
                )
            below = f.metadata["rule"].below
            if below is not None and getattr(self, f.name) >= getattr(self, below):
                raise ConfigError(
                    f"{show_value(getattr(self, f.name))} is not below {self.SECTION}.{below} "
                    f"({show_value(getattr(self, below))})",
                    key=f"{self.SECTION}.{f.name}",
                )


@dataclass(frozen=True)
class LinkConfig(_Section):
    """The MAVLink connection to the autopilot."""

    SECTION: ClassVar[str] = "link"

    url: str = _setting(
        "udpin:127.0.0.1:14551",
        "where the autopilot is: serial port or socket",
        check=parse_link_url,
    )
    system_id: int = _setting(
        0, "our MAVLink system id; 0 = the autopilot's, from its HEARTBEAT", min=0, max=255
    )
    component_id: int = _setting(
        196, "our MAVLink component id (196 = MAV_COMP_ID_OBSTACLE_AVOIDANCE)", min=1, max=255
    )
    autopilot_system_id: int = _setting(
        0, "system id of the autopilot to follow; 0 = the first heard", min=0, max=255
    )
    autopilot_component_id: int = _setting(
        1, "component id of the autopilot (1 = MAV_COMP_ID_AUTOPILOT1)", min=1, max=255
    )
    gcs_system_ids: tuple[int, ...] = _setting(
        (255,), "system ids of ground stations on the link; any other system but the "
        "autopilot's is dropped and counted", check=lambda v: _system_ids(v)
    )
    heartbeat_timeout_s: float = _setting(
        2.0, "the link is lost after this long without an autopilot HEARTBEAT", min=0.5, max=30
    )
    pose_rate_hz: float = _setting(
        30.0, "LOCAL_POSITION_NED rate requested with SET_MESSAGE_INTERVAL", min=1, max=200
    )
    attitude_rate_hz: float = _setting(
        30.0, "ATTITUDE rate requested with SET_MESSAGE_INTERVAL", min=1, max=200
    )
    command_timeout_s: float = _setting(
        1.0, "wait this long for a COMMAND_ACK before resending", min=0.05, max=10
    )
    command_retries: int = _setting(
        3, "resend an unacknowledged command this many times", min=0, max=10
    )
    signing_key_file: str = _setting(
        "", "MAVLink 2 signing key file (owner-only); empty = no signing"
    )
    accept_unsigned: bool = _setting(
        False, "with a signing key, still accept unsigned messages (while changing over)"
    )

    @property
    def endpoint(self) -> LinkUrl:
        """`url` parsed (it was validated on construction, so this cannot fail)."""
        return parse_link_url(self.url)


@dataclass(frozen=True)
class MissionConfig(_Section):
    """Downloading and following the autopilot's mission."""

    SECTION: ClassVar[str] = "mission"

    start_on_auto: bool = _setting(
        False, "selecting AUTO starts the avoidd mission (the daemon switches to GUIDED)"
    )
    refresh_interval_s: float = _setting(
        5.0, "re-download the mission this often and compare", min=0.5, max=600
    )
    item_timeout_s: float = _setting(
        0.5, "per-item retry timeout while downloading the mission", min=0.05, max=10
    )
    item_retries: int = _setting(5, "retries per mission item", min=0, max=20)
    acceptance_radius_m: float = _setting(
        0.3, "a waypoint is reached within this distance", min=0.05, max=10
    )
    max_leg_m: float = _setting(
        300.0, "a mission with an item further than this from the one before (or from "
        "home) is refused", min=1, max=100000
    )


@dataclass(frozen=True)
class GuidanceConfig(_Section):
    """The setpoint stream sent to the autopilot in GUIDED."""

    SECTION: ClassVar[str] = "guidance"

    setpoint_rate_hz: float = _setting(20.0, "SET_POSITION_TARGET_LOCAL_NED rate", min=1, max=100)
    cruise_speed_m_s: float = _setting(
        3.0,
        "horizontal cruise speed; DO_CHANGE_SPEED overrides it in flight",
        min=0.1,
        max=20,
        at_most="max_speed_m_s",
    )
    max_speed_m_s: float = _setting(8.0, "hard limit on commanded speed", min=0.1, max=30)
    max_accel_m_s2: float = _setting(2.0, "limit on commanded acceleration", min=0.1, max=20)
    takeoff_alt_tolerance_m: float = _setting(
        0.3,
        "take-off is complete within this distance of the target altitude",
        min=0.05,
        max=5,
    )
    mode: str = _setting("smooth", "smooth (a time-parameterised path) or thesis (one "
                         "waypoint at a time, map at 2 Hz)", choices=("smooth", "thesis"))
    yaw_rate_deg_s: float = _setting(90.0, "limit on the commanded yaw rate", min=5, max=360)
    max_lead_m: float = _setting(2.0, "the position target runs at most this far ahead of "
                                 "the vehicle", min=0.2, max=10)
    latency_budget_m: float = _setting(0.3, "on a slow link the speed is capped so the "
                                       "vehicle flies at most this far in one TIMESYNC round "
                                       "trip; 0 = no cap", min=0, max=5)
    map_budget_m: float = _setting(1.5, "on late or slow maps (a CPU short of time) the speed "
                                   "is capped so the vehicle flies at most this far blind, "
                                   "from the newest map's frame until the next map is acted "
                                   "on; 0 = no cap", min=0, max=10)
    thesis_accept_m: float = _setting(0.15, "thesis mode: the next path waypoint is sent "
                                      "within this distance", min=0.05, max=2)
    target: str = _setting("position_velocity", "position_velocity (the path as position "
                           "targets with velocity feed-forward, tracked by the autopilot) or "
                           "velocity (velocity targets, tracked on the companion; ArduPilot's "
                           "simple avoidance applies to them in GUIDED)",
                           choices=("position_velocity", "velocity"))
    velocity_gain: float = _setting(1.0, "target velocity: 1/s of speed per metre the vehicle "
                                    "is off the path reference", min=0.2, max=3)


def _system_ids(ids: tuple[int, ...]) -> None:
    for item in ids:
        if not 1 <= item <= 255:
            raise ValueError(f"{item} is not a system id (1 to 255)")


def _one_of(value: int, allowed: tuple[int, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{value} is not allowed (choose one of: "
                         f"{', '.join(map(str, allowed))})")


@dataclass(frozen=True)
class CameraConfig(_Section):
    """The depth camera: where frames come from, its intrinsics, and how it is mounted."""

    SECTION: ClassVar[str] = "camera"

    source: str = _setting(
        "sim", "sim (the simulator's camera socket), v4l2 (a RealSense depth node), "
        "replay (a recording), or none (no camera: never flies where it has not seen)",
        choices=("sim", "v4l2", "replay", "none"))
    sim_socket: str = _setting("/tmp/avoidd-camera.sock", "simulator camera socket path")
    device: str = _setting("/dev/video2", "V4L2 device of the depth stream (v4l2)")
    replay_path: str = _setting("", "recording folder or PNG folder (replay)")
    width: int = _setting(640, "depth image width in pixels", min=16, max=1280)
    height: int = _setting(480, "depth image height in pixels", min=16, max=800)
    fps: int = _setting(30, "frames per second requested (v4l2)", min=1, max=90)
    fx: float = _setting(382.0, "focal length x in pixels", min=10, max=5000)
    fy: float = _setting(382.0, "focal length y in pixels", min=10, max=5000)
    cx: float = _setting(320.0, "principal point x in pixels", min=0, max=1280)
    cy: float = _setting(240.0, "principal point y in pixels", min=0, max=800)
    depth_scale_m: float = _setting(0.001, "metres per depth unit", min=1e-5, max=0.1)
    latency_s: float = _setting(0.0, "exposure-to-arrival delay subtracted from v4l2 stamps",
                                min=0, max=0.5)
    mount_x_m: float = _setting(0.10, "camera position forward of the body origin", min=-2,
                                max=2)
    mount_y_m: float = _setting(0.0, "camera position right of the body origin", min=-2, max=2)
    mount_z_m: float = _setting(-0.10, "camera position below the body origin (negative: "
                                "above)", min=-2, max=2)
    mount_roll_deg: float = _setting(0.0, "camera roll about its optical axis", min=-180,
                                     max=180)
    mount_pitch_deg: float = _setting(0.0, "camera tilt, up positive", min=-90, max=90)
    mount_yaw_deg: float = _setting(0.0, "camera heading from forward, right positive",
                                    min=-180, max=180)


@dataclass(frozen=True)
class PerceptionConfig(_Section):
    """Turning depth frames into map updates: the thesis's filters, done in the image."""

    SECTION: ClassVar[str] = "perception"

    min_depth_m: float = _setting(0.3, "closer depths are dropped", min=0.05, max=5,
                                  below="max_depth_m")
    max_depth_m: float = _setting(5.0, "further depths are dropped (they only carve free "
                                  "space up to map.max_range_m)", min=0.5, max=20)
    median_ksize: int = _setting(5, "median filter size, 0 = off", min=0, max=5,
                                 check=lambda v: _one_of(v, (0, 3, 5)))
    flying_pixel_m: float = _setting(0.1, "drop a pixel this far (per metre of depth) from "
                                     "its neighbours", min=0.01, max=1)
    decimation: int = _setting(2, "keep every n-th pixel in each direction (1, 2 or 4)",
                               min=1, max=4, check=lambda v: _one_of(v, (1, 2, 4)))
    min_points_per_voxel: int = _setting(2, "voxels with fewer points are noise", min=1,
                                         max=50)
    airframe_half_x_m: float = _setting(0.35, "half length of the airframe box ignored",
                                        min=0, max=2)
    airframe_half_y_m: float = _setting(0.35, "half width of the airframe box ignored", min=0,
                                        max=2)
    airframe_half_z_m: float = _setting(0.2, "half height of the airframe box ignored", min=0,
                                        max=2)
    ground_clearance_m: float = _setting(0.15, "points this close to the ground are dropped "
                                         "while near it (take-off pad)", min=0, max=1)
    pose_tolerance_s: float = _setting(0.05, "a frame with no pose this close in time is "
                                       "dropped", min=0.005, max=0.5)
    pose_wait_s: float = _setting(0.5, "how long a frame waits for the pose at its time to "
                                  "come over MAVLink (a slow link delays poses)", min=0.05,
                                  max=2)
    no_return_free_m: float = _setting(3.5, "large patches of pixels with no depth prove "
                                       "this much space along them empty", min=0, max=10)


@dataclass(frozen=True)
class MapConfig(_Section):
    """The OctoMap local map."""

    SECTION: ClassVar[str] = "map"

    resolution_m: float = _setting(0.1, "voxel size", min=0.02, max=1)
    prob_hit: float = _setting(0.7, "occupancy probability of a hit", min=0.51, max=0.99)
    prob_miss: float = _setting(0.4, "occupancy probability of a miss", min=0.01, max=0.49)
    clamping_min: float = _setting(0.12, "lower clamping probability", min=0.001, max=0.49)
    clamping_max: float = _setting(0.97, "upper clamping probability", min=0.51, max=0.999)
    max_range_m: float = _setting(5.0, "rays carve free space up to this range", min=0.5,
                                  max=20)
    window_x_m: float = _setting(20.0, "rolling window length (north) kept around the vehicle",
                                 min=4, max=200)
    window_y_m: float = _setting(20.0, "rolling window width (east)", min=4, max=200)
    window_z_m: float = _setting(8.0, "rolling window height", min=2, max=100)
    dynamic_clear_s: float = _setting(1.0, "seen-free voxels of moving obstacles are gone "
                                      "after this", min=0.1, max=10)
    snapshot_rate_hz: float = _setting(10.0, "map snapshots for the planner", min=0.5, max=30)


@dataclass(frozen=True)
class PlanningConfig(_Section):
    """The path planner, the drone box it checks, and when it replans."""

    SECTION: ClassVar[str] = "planning"

    planner: str = _setting("informed_rrt_star", "path planner", choices=tuple(PLANNERS))
    range_m: float = _setting(4.0, "longest motion the planner adds to its tree", min=0.2,
                              max=50)
    rewire_factor: float = _setting(1.5, "Informed-RRT* rewiring radius factor", min=1.0,
                                    max=10)
    box_x_m: float = _setting(0.8, "drone box length, real size plus margin", min=0.1, max=5)
    box_y_m: float = _setting(0.8, "drone box width", min=0.1, max=5)
    box_z_m: float = _setting(0.5, "drone box height", min=0.05, max=5)
    margin_m: float = _setting(0.1, "part of the box on each side that is margin", min=0,
                               max=1)
    footprint: str = _setting("oriented", "the disc the box sweeps at any yaw, or the box "
                              "checked facing along the path", choices=("disc", "oriented"))
    state_box_x_m: float = _setting(20.0, "planning state space length (north)", min=2,
                                    max=200)
    state_box_y_m: float = _setting(20.0, "planning state space width (east)", min=2, max=200)
    state_box_z_m: float = _setting(4.0, "planning state space height", min=1, max=100)
    min_altitude_m: float = _setting(0.8, "lowest altitude above home a path may use",
                                     below="max_altitude_m", min=0,
                                     max=100)
    max_altitude_m: float = _setting(30.0, "highest altitude above home a path may use",
                                     min=0.5, max=1000)
    fence_radius_m: float = _setting(0.0, "paths stay within this distance of home; 0 = no "
                                     "fence", min=0, max=100000)
    repair_radius_m: float = _setting(1.5, "an invalid start or goal moves to the nearest free "
                                      "state within this distance", min=0, max=10)
    feasible_budget_s: float = _setting(0.08, "time for the first safe path", min=0.005,
                                        max=10)
    refine_budget_s: float = _setting(0.1, "time to shorten it afterwards", min=0, max=10)
    thesis_solve_s: float = _setting(1.0, "thesis mode: Informed-RRT* solve time", min=0.05,
                                     max=30)
    lookahead_m: float = _setting(12.0, "each map update re-checks this much of the path",
                                  min=1, max=200)
    stray_m: float = _setting(1.0, "replan when the vehicle is this far off the path",
                              min=0.2, max=20)
    retry_s: float = _setting(1.0, "after a failed plan, hold and retry after this",
                              min=0.1, max=60)
    predict_movers: bool = _setting(True, "track what moves in the map, stop short of where "
                                    "it will be and step out of its way")
    mover_speed_m_s: float = _setting(2.0, "cruise at most this for 20 s after something was "
                                      "seen to move", min=0.3, max=20)
    max_detour: float = _setting(4.0, "hold when a leg has flown this many times its "
                                 "straight length without getting closer", min=1.5, max=100)
    no_progress_s: float = _setting(30.0, "hold when a leg has got no closer to its goal "
                                    "for this long", min=5, max=3600)


@dataclass(frozen=True)
class SafetyConfig(_Section):
    """The failsafe ladder: how old each input may get before the vehicle holds."""

    SECTION: ClassVar[str] = "safety"

    camera_timeout_s: float = _setting(0.3, "hold when no depth frame came for this long",
                                       min=0.05, max=5)
    camera_frozen_s: float = _setting(0.3, "hold when depth frames repeat unchanged for this "
                                      "long; 0 = off (a noise-free simulated camera)", min=0,
                                      max=5)
    pose_timeout_s: float = _setting(0.5, "hold when no LOCAL_POSITION_NED came for this long",
                                     min=0.05, max=5)
    pose_jump_m: float = _setting(1.0, "a position estimate step this large that the velocity "
                                  "does not explain (a GPS glitch) holds and resets the map; "
                                  "0 = off", min=0, max=20)
    pose_settle_s: float = _setting(1.0, "hold this long after a pose jump while the map is "
                                    "rebuilt", min=0.1, max=10)
    map_timeout_s: float = _setting(1.0, "hold when the planner got no new map for this long",
                                    min=0.1, max=10)
    planner_timeout_s: float = _setting(2.0, "hold and restart the planner when it has not "
                                        "answered for this long", min=0.2, max=30)
    hold_kind: str = _setting("position", "position (zero-velocity target in GUIDED) or brake "
                              "(BRAKE mode)", choices=("position", "brake"))


@dataclass(frozen=True)
class BackstopConfig(_Section):
    """OBSTACLE_DISTANCE from the depth frames, so ArduPilot's own proximity avoidance can
    stop the vehicle if our planner fails."""

    SECTION: ClassVar[str] = "backstop"

    obstacle_distance: bool = _setting(True, "stream OBSTACLE_DISTANCE (72 sectors, body "
                                       "frame) for ArduPilot's PRX1_TYPE 2")
    rate_hz: float = _setting(10.0, "OBSTACLE_DISTANCE messages per second, one per frame at "
                              "most", min=10, max=30)
    band_half_height_m: float = _setting(0.5, "points this far above or below the vehicle "
                                         "count; ground and ceiling do not", min=0.1, max=2)
    max_range_m: float = _setting(8.0, "horizontal range reported; further is no obstacle",
                                  min=1, max=10)


def _folder(value: str) -> None:
    if not value.startswith("/"):
        raise ValueError(f"{show_value(value)} is not an absolute path")


@dataclass(frozen=True)
class RecordingConfig(_Section):
    """The service's own flight logs (avoidd/flight_logs.py): a tlog of every flight."""

    SECTION: ClassVar[str] = "recording"

    flight_logs: bool = _setting(True, "write a tlog of every flight, arm to disarm, both "
                                 "directions, named by its UTC start")
    folder: str = _setting("/var/lib/avoidd/flights", "where (absolute; avoidd.service may "
                           "write under /var/lib/avoidd)", check=_folder)
    max_total_mb: float = _setting(1000.0, "the flight logs together stay under this; the "
                                   "oldest are deleted first", min=1, max=1_000_000)


def _folder_or_none(value: str) -> None:
    if value:
        _folder(value)


# Settings a GCS may change as parameters of avoidd's component (avoidd.tuning), and the
# only ones gcs.params_file may hold.
GCS_TUNABLE = ("guidance.cruise_speed_m_s", "guidance.map_budget_m", "planning.margin_m")


@dataclass(frozen=True)
class GcsConfig(_Section):
    """What the ground station sees of avoidd (avoidd.gcs_state) and may tune
    (avoidd.tuning)."""

    SECTION: ClassVar[str] = "gcs"

    named_value_rate_hz: float = _setting(1.0, "NAMED_VALUE_FLOAT state messages per second "
                                          "(five values, 150 bytes each time); 0 = off",
                                          min=0, max=2)
    params_file: str = _setting("/var/lib/avoidd/params.yaml", "where values set from the "
                                "GCS are kept (absolute); read after this file, so they "
                                "win; \"\" = not kept", check=_folder_or_none)
def _host(value: str) -> None:
    if not value or any(c.isspace() for c in value):
        raise ValueError(f"{show_value(value)} is not a host name or address")


def _mcap_file(value: str) -> None:
    if value and not value.endswith(".mcap"):
        raise ValueError(f"{show_value(value)} does not end in .mcap")


@dataclass(frozen=True)
class ViewConfig(_Section):
    """The live 3D view (the `view` extra): a Foxglove WebSocket server on the companion,
    and optionally an MCAP recording of what it streams."""

    SECTION: ClassVar[str] = "view"

    enabled: bool = _setting(False, "serve the live view (needs pip install 'avoidd[view]')")
    host: str = _setting("127.0.0.1", "address the server listens on; 0.0.0.0 for a ground "
                         "station on the network", check=_host)
    port: int = _setting(8765, "WebSocket port Foxglove or Lichtblick connects to; 0 = any "
                         "free one (the log says which)", min=0, max=65535)
    rate_hz: float = _setting(2.0, "scene updates per second (pose, path, sectors, health); "
                              "the map and the depth image at most this often too", min=0.2,
                              max=10)
    max_kbit_s: float = _setting(200.0, "bandwidth cap of the whole stream; a message over "
                                 "it is dropped, never queued", min=8, max=100000)
    voxel_radius_m: float = _setting(6.0, "occupied voxels within this distance of the "
                                     "vehicle are shown", min=0.5, max=50)
    max_voxels: int = _setting(3000, "at most this many voxels per map message, the nearest",
                               min=10, max=100000)
    image_width_px: int = _setting(160, "the depth image is decimated to at most this wide",
                                   min=16, max=1280)
    mcap_file: str = _setting("", "also record the stream to this .mcap file (one there is "
                              "kept: a new one gets the UTC time in its name); empty = no "
                              "recording", check=_mcap_file)


@dataclass(frozen=True)
class LoggingConfig(_Section):
    """Daemon log output (to stderr, which systemd sends to the journal)."""

    SECTION: ClassVar[str] = "logging"

    level: str = _setting(
        "info", "least severe level logged", choices=("debug", "info", "warning", "error")
    )


@dataclass(frozen=True)
class Config:
    """The whole configuration; one field per YAML section."""

    link: LinkConfig = field(default_factory=LinkConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    map: MapConfig = field(default_factory=MapConfig)
    planning: PlanningConfig = field(default_factory=PlanningConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    backstop: BackstopConfig = field(default_factory=BackstopConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)
    gcs: GcsConfig = field(default_factory=GcsConfig)
    view: ViewConfig = field(default_factory=ViewConfig)
    logging: LoggingConfig = field(default_factory=LoggingConfig)


# The shipped config.yaml, every comment included, is about 15 kB.
MAX_CONFIG_BYTES = 64 * 1024


def default_config() -> Config:
    """The defaults: they fly the simulator demo."""
    return Config()


def _read_config_file(path: str | Path, source: str) -> str:
    """The file's text, if it is a regular file no larger than MAX_CONFIG_BYTES: a device
    (/dev/zero), a FIFO (which would block start-up until a writer comes) or a huge file
    (PyYAML reads about 20 kB a second of it) is refused before it is read."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise ConfigError(f"cannot read: {err.strerror or err}", source=source) from err
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ConfigError("not a regular file (a device, FIFO or directory cannot be a "
                          "config)", source=source)
    with os.fdopen(fd, "rb") as f:
        if st.st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{st.st_size} bytes, over the {MAX_CONFIG_BYTES} byte limit "
                              "of a config file", source=source)
        try:
            data = f.read(MAX_CONFIG_BYTES + 1)
        except OSError as err:
            raise ConfigError(f"cannot read: {err.strerror or err}", source=source) from err
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"over the {MAX_CONFIG_BYTES} byte limit of a config file",
                          source=source)
    return data.decode("utf-8")


def load_config(path: str | Path) -> Config:
    """Read and validate one YAML file, then the values set from the GCS over it
    (`gcs.params_file`, when it exists); every problem is a ConfigError naming file and key."""
    source = str(path)
    data = _load_yaml(path, source)
    config = config_from_mapping(data, source)
    params = config.gcs.params_file
    if not params or not os.path.lexists(params):
        return config
    return config_from_mapping(_with_overrides(data, _load_yaml(params, params), params), params)


def _with_overrides(data: Any, overrides: Any, source: str) -> dict[str, Any]:
    """`data` with the GCS's values over it: only GCS_TUNABLE settings may be there."""
    if overrides is None:  # an empty file
        overrides = {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"expected a mapping of sections, got {show_value(overrides)}",
                          source=source)
    merged = {name: dict(body or {}) for name, body in data.items()}
    for name, body in overrides.items():
        if not isinstance(body, Mapping):
            raise ConfigError(f"expected a mapping of settings, got {show_value(body)}",
                              key=_key_name(name), source=source)
        for key, value in body.items():
            dotted = f"{_key_name(name)}.{_key_name(key)}"
            if dotted not in GCS_TUNABLE:
                raise ConfigError(f"not a setting the GCS may change (those are: "
                                  f"{', '.join(GCS_TUNABLE)})", key=dotted, source=source)
            merged.setdefault(name, {})[key] = value
    return merged


def _load_yaml(path: str | Path, source: str) -> Any:
    try:
        text = _read_config_file(path, source)
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"not UTF-8 text ({err.reason} at byte {err.start})", source=source
        ) from err
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ConfigError(
            f"{where}invalid YAML: {err.problem or err.context}", source=source
        ) from err
    except yaml.YAMLError as err:
        raise ConfigError(f"invalid YAML: {err}", source=source) from err
    except RecursionError as err:
        raise ConfigError("invalid YAML: nested too deeply", source=source) from err
    except Exception as err:
        # PyYAML's safe constructors let plain exceptions through for values they cannot
        # build (2001-02-30, `!!bool maybe`, a bare `!!timestamp`, an int past Python's
        # 4300-digit limit): whatever it is, the text is what is wrong.
        raise ConfigError(
            f"invalid YAML: a value cannot be read ({type(err).__name__}: {err})",
            source=source,
        ) from err
    return data


def config_from_mapping(data: Mapping[str, Any], source: str = "<config>") -> Config:
    """Validate an already-parsed document; missing keys take their defaults."""
    try:
        return _build(data)
    except ConfigError as err:
        raise err.with_source(source) from err


# --- validation machinery ---------------------------------------------------------------

_SCALAR_TYPES = (bool, int, float, str)
_INT_LIST = tuple[int, ...]  # a YAML list of integers, held as a tuple (the config is frozen)
_FLOAT_MAX = int(sys.float_info.max)
_FLOAT_MIN = -_FLOAT_MAX


@functools.cache
def _field_types(cls: type) -> dict[str, type]:
    """Resolved annotations (this module uses `from __future__ import annotations`)."""
    hints = typing.get_type_hints(cls)
    types = {f.name: hints[f.name] for f in fields(cls)}
    for name, tp in types.items():
        if tp not in _SCALAR_TYPES and tp != _INT_LIST:
            raise TypeError(f"{cls.__name__}.{name}: unsupported setting type {tp!r}")
    return types


@functools.cache
def _sections() -> Mapping[str, type[_Section]]:
    """Section name -> its dataclass, in file order."""
    hints = typing.get_type_hints(Config)
    return MappingProxyType({f.name: hints[f.name] for f in fields(Config)})


def _check_value(key: str, value: Any, tp: type, rule: _Rule) -> Any:
    """Check one value against its type and rule; return it, int->float coerced."""
    if tp == _INT_LIST:
        value = _int_list(key, value)
    elif tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {show_value(value)}", key=key)
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            # repr: `show_value` writes 5.0 as 5, which reads as an integer here.
            shown = repr(value) if isinstance(value, float) else show_value(value)
            raise ConfigError(f"expected an integer, got {shown}", key=key)
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"expected a number, got {show_value(value)}", key=key)
        if isinstance(value, int) and not _FLOAT_MIN <= value <= _FLOAT_MAX:
            # float() and math.isfinite() raise OverflowError on such an int.
            raise ConfigError(f"{show_value(value)} is too large for a number", key=key)
        if not math.isfinite(value):
            raise ConfigError(f"expected a finite number, got {show_value(value)}", key=key)
        value = float(value)
    elif tp is str and not isinstance(value, str):
        raise ConfigError(f"expected a string, got {show_value(value)}", key=key)

    if (rule.min is not None and value < rule.min) or (rule.max is not None and value > rule.max):
        raise ConfigError(
            f"{show_value(value)} is out of range ({show_value(rule.min)} to "
            f"{show_value(rule.max)})", key=key)
    if rule.choices is not None and value not in rule.choices:
        close = difflib.get_close_matches(value.lower(), rule.choices, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ConfigError(
            f"{value!r} is not allowed ({hint}choose one of: {', '.join(rule.choices)})", key=key
        )
    if rule.check is not None:
        try:
            rule.check(value)
        except ValueError as err:
            raise ConfigError(str(err), key=key) from err
    return value


def _int_list(key: str, value: Any) -> tuple[int, ...]:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"expected a list of integers, got {show_value(value)}", key=key)
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int):
            raise ConfigError(f"expected a list of integers, got {show_value(item)} in it", key=key)
    return tuple(value)


def _build(data: Any) -> Config:
    sections = _sections()
    if data is None:
        raise ConfigError(f"the document is empty (expected sections: {', '.join(sections)})")
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of sections ({', '.join(sections)}), got {show_value(data)}"
        )
    for name in data:
        if name not in sections:
            raise ConfigError(f"unknown section ({_suggest(name, sections, None)})",
                              key=_key_name(name))
    built: dict[str, _Section] = {}
    for name, cls in sections.items():
        body = data.get(name)
        if body is None:  # `link:` with every key commented out
            body = {}
        if not isinstance(body, Mapping):
            raise ConfigError(f"expected a mapping of settings, got {show_value(body)}", key=name)
        allowed = [f.name for f in fields(cls)]
        for key in body:
            if key not in allowed:
                raise ConfigError(
                    f"unknown key ({_suggest(key, allowed, name)})",
                    key=f"{name}.{_key_name(key)}",
                )
        built[name] = cls(**body)
    return Config(**built)


def _suggest(word: object, allowed: Iterable[str], section: str | None) -> str:
    """`did you mean ...?` by spelling, else by a setting of that name in another section,
    else the list of what is allowed."""
    allowed = list(allowed)
    prefix = f"{section}." if section else ""
    text = _key_name(word)
    close = difflib.get_close_matches(text, allowed, n=1)
    if close:
        return f"did you mean {prefix}{close[0]}?"
    for other, cls in _sections().items():
        if other != section and text in {f.name for f in fields(cls)}:
            return f"did you mean {other}.{text}?"
    kind = "keys" if section else "sections"
    return f"allowed {kind}: {', '.join(allowed)}"


def _key_name(key: object) -> str:
    """A mapping key as text; a huge integer key is described, as str() would raise."""
    return show_value(key) if isinstance(key, int) and not isinstance(key, bool) else str(key)


def show_value(value: Any) -> str:
    """A value as the operator wrote it in YAML."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    if isinstance(value, int):
        if value.bit_length() > 256:  # str() refuses past 4300 digits, and nobody reads them
            return f"an integer of {math.floor(math.log10(abs(value))) + 1} digits"
        return str(value)
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return repr(value)


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects a key written twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Mark] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                continue
            key = self.construct_object(key_node)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"duplicate key {show_value(key)} (first at line {seen[key].line + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


def _check_schema() -> None:
    """Fail at import, not in flight, if a section is declared inconsistently."""
    for name, cls in _sections().items():
        if name != cls.SECTION:
            raise TypeError(f"Config.{name} holds {cls.__name__} whose SECTION is {cls.SECTION!r}")
        _field_types(cls)
        for f in fields(cls):
            rule = f.metadata["rule"]
            for sibling in (rule.at_most, rule.below):
                if sibling is not None and sibling not in {g.name for g in fields(cls)}:
                    raise TypeError(f"{cls.__name__}.{f.name}: names no field {sibling!r}")


_check_schema()
