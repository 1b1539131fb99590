"""The config tree turned into the settings objects the modules take: the one place where
they are derived.

The defaults live in avoidd/config.py only; the modules' settings classes have none of
their own, so a value reaches a module from the YAML file or its config default, never from
a second declaration that could drift from it.
"""

from __future__ import annotations

import time

from avoidd.config import Config, ConfigError, LinkConfig
from avoidd.mavlink.session import SessionSettings
from avoidd.mavlink.signing import KeyFileError, SigningSettings, read_key_file, timestamp_of

KEY_FILE_FIELD = "link.signing_key_file"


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
