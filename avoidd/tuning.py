"""Settings a GCS tunes as MAVLink parameters of avoidd's component, and when it may.

Each parameter is a config setting (config.GCS_TUNABLE): its range and cross-checks are the
config's own, applied by building the section anew with the value, so a value the config
file would refuse is refused here with the same words. Some are refused while armed, where a
change in flight is unsafe. Pure: the companion answers the protocol, applies what is
accepted and has it kept (gcs.params_file, read back by the config loader).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from avoidd.config import GCS_TUNABLE, Config, ConfigError, show_value

__all__ = ["TUNABLES", "SetOutcome", "Tunable", "by_name", "decide_set", "value_of"]


@dataclass(frozen=True)
class Tunable:
    name: str  # the MAVLink param_id, at most 16 characters
    key: str  # section.setting in the config
    armed: str  # "any": any time; "lower": only lowered while armed; "never": not armed
    why: str  # what is unsafe about changing it while armed (for "lower" and "never")


TUNABLES = (
    Tunable("AVD_CRUISE_SPD", "guidance.cruise_speed_m_s", "any", ""),
    Tunable("AVD_MAP_BUDGET", "guidance.map_budget_m", "lower",
            "more would fly further blind on late maps"),
    Tunable("AVD_MARGIN", "planning.margin_m", "never",
            "the planner is rebuilt with it"),
)
_SIGNIFICANT = 6  # a float32 carries about 7 digits: 0.15 arrives as 0.150000006


@dataclass(frozen=True)
class SetOutcome:
    """What a PARAM_SET did: the config to fly on (None: refused, nothing changed), the
    value to answer with (the new one, or the one in force) and one line saying why."""

    config: Config | None
    value: float
    text: str


def by_name(name: str) -> Tunable | None:
    return next((t for t in TUNABLES if t.name == name), None)


def value_of(config: Config, tunable: Tunable) -> float:
    section, setting = tunable.key.split(".")
    return float(getattr(getattr(config, section), setting))


def decide_set(config: Config, tunable: Tunable, value: float, armed: bool) -> SetOutcome:
    """Whether `value` may replace the setting now, and the config with it."""
    old = value_of(config, tunable)
    if math.isfinite(value):
        value = float(f"{value:.{_SIGNIFICANT}g}")
    if armed and (tunable.armed == "never" or (tunable.armed == "lower" and value > old)):
        rule = "not while armed" if tunable.armed == "never" else "only lowered while armed"
        return SetOutcome(None, old, f"{tunable.name} refused: {rule} ({tunable.why})")
    section, setting = tunable.key.split(".")
    try:
        body = dataclasses.replace(getattr(config, section), **{setting: value})
    except ConfigError as err:
        return SetOutcome(None, old, f"{tunable.name} refused: {err.key}: {err.problem}")
    return SetOutcome(dataclasses.replace(config, **{section: body}), value,
                      f"{tunable.name} set to {show_value(value)} ({tunable.key})")


def _check() -> None:
    """Fail at import if the table and the config disagree."""
    if tuple(t.key for t in TUNABLES) != GCS_TUNABLE:
        raise TypeError("avoidd.tuning.TUNABLES and config.GCS_TUNABLE name other settings")
    for t in TUNABLES:
        if len(t.name) > 16:
            raise TypeError(f"{t.name}: a MAVLink param_id holds 16 characters")
        value_of(Config(), t)


_check()
