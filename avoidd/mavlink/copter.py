"""ArduPilot Copter facts used on both sides of the link (daemon and simulator)."""

from __future__ import annotations

from enum import IntEnum


class CopterMode(IntEnum):
    """HEARTBEAT.custom_mode values of ArduPilot Copter."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    POSHOLD = 16
    BRAKE = 17
    GUIDED_NOGPS = 20
    SMART_RTL = 21


def mode_name(custom_mode: int) -> str:
    try:
        return CopterMode(custom_mode).name
    except ValueError:
        return f"MODE{custom_mode}"
