"""The few ArduPilot parameters the simulator models, as SimOptions fields.

A parameter is read and written in ArduPilot's units (WPNAV_ACCEL in cm/s/s) and stored in
the options' (m/s^2). Writing one builds new options, so SimOptions' checks apply: a value
they reject is refused as ArduPilot refuses a read-only one, with the old value echoed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from avoidd.mavlink.codec import mavlink
from avoidd.sim.options import SimOptions


@dataclass(frozen=True)
class Param:
    name: str
    option: str  # the SimOptions field it is
    per_unit: float  # parameter value = option value * per_unit
    mav_type: int  # MAV_PARAM_TYPE ArduPilot declares it with


PARAMS: tuple[Param, ...] = (
    Param("GUID_TIMEOUT", "guid_timeout_s", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
    Param("WPNAV_ACCEL", "max_accel_m_s2", 100.0, mavlink.MAV_PARAM_TYPE_REAL32),
    Param("PSC_JERK_XY", "max_jerk_m_s3", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
    Param("AVOID_ENABLE", "avoid_enable", 1.0, mavlink.MAV_PARAM_TYPE_INT8),
    Param("AVOID_MARGIN", "avoid_margin_m", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
)
BY_NAME = {p.name: p for p in PARAMS}
# AVOID_ENABLE's bits: 1 fence, 2 proximity sensor. ArduPilot's default, 3, is both; the
# simulator models only the proximity part, so any value with bit 2 enables it.
AVOID_PROXIMITY_BIT = 2
AVOID_ENABLED_VALUE = 3.0


def index_of(name: str) -> int | None:
    p = BY_NAME.get(name)
    return None if p is None else PARAMS.index(p)


def value(options: SimOptions, name: str) -> float:
    """`name`'s value in ArduPilot's units (KeyError for a parameter not modelled)."""
    p = BY_NAME[name]
    if p.option == "avoid_enable":
        return AVOID_ENABLED_VALUE if options.avoid_enable else 0.0
    return float(getattr(options, p.option)) * p.per_unit


def with_value(options: SimOptions, name: str, new: float) -> SimOptions:
    """The options with `name` set to `new` (ArduPilot's units); SimOptionsError if the
    options refuse it, KeyError for a parameter not modelled."""
    p = BY_NAME[name]
    if p.option == "avoid_enable":
        return replace(options, avoid_enable=bool(int(new) & AVOID_PROXIMITY_BIT))
    return replace(options, **{p.option: float(new) / p.per_unit})
