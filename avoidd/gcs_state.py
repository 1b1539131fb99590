"""What avoidd is doing, for the GCS: NAMED_VALUE_FLOAT from avoidd's own component.

Mission Planner lists them in its Quick tab's choices (as MAV_AVD_CLEAR and so on) and
MAVProxy graphs them (`graph NAMED_VALUE_FLOAT[AVD_CLEAR].value`). Five values go out
together once a period (`gcs.named_value_rate_hz`); each is one 30-byte MAVLink 2 frame (43
signed), so 1 Hz costs 150 bytes a second, about 3 % of a 57600-baud radio. Pure: the
companion schedules, this builds, both from the state and time they are given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

__all__ = ["CLEARANCE_REACH_M", "UNKNOWN", "CapReason", "GcsState", "PlannerState",
           "named_value_messages", "next_send_s", "planner_state"]

UNKNOWN = -1.0  # a value not known yet (no map, no pose): graphs stay finite
CLEARANCE_REACH_M = 4.0  # AVD_CLEAR is this when nothing mapped is nearer
_NAME_LEN = 10  # MAVLink: NAMED_VALUE_FLOAT.name is char[10]


class PlannerState(IntEnum):
    """AVD_STATE: what the daemon does with the vehicle."""

    IDLE = 0  # no mission flying: on the ground, or waiting for armed + GUIDED
    TAKEOFF = 1  # climbing to the take-off height
    FLYING = 2  # flying a planned path
    PLANNING = 3  # holding while a path is planned
    GAVE_UP = 4  # no way found: holding for the pilot
    FAILSAFE = 5  # held by a failsafe (camera, pose, map or planner)
    PAUSED = 6  # the pilot left GUIDED
    HANDED_OVER = 7  # LAND or RTL: the autopilot finishes the flight
    FINISHED = 8  # the mission ended: holding


class CapReason(IntEnum):
    """AVD_CAPWHY: what sets AVD_SPDCAP."""

    MISSION = 0  # the mission's own speed (cruise, or its DO_CHANGE_SPEED)
    LINK = 1  # a slow link (guidance.latency_budget_m)
    MAPS = 2  # late or slow maps (guidance.map_budget_m)
    MOVERS = 3  # something moving is about (planning.mover_speed_m_s)
    RANGE = 4  # the camera's range: no faster than it can stop within what it can see


@dataclass(frozen=True)
class GcsState:
    """The values sent; None where not known yet."""

    clearance_m: float | None  # to the nearest mapped obstacle; inf: none within reach
    state: PlannerState
    speed_cap_m_s: float | None  # the speed a leg flies at now
    cap_reason: CapReason
    map_age_s: float | None  # of the newest map handed to planning


def planner_state(phase: str, failsafe: bool, leg: str, takeoff: bool) -> PlannerState:
    """The state from the sequencer's `phase` (avoidd.mission.sequencer.Phase's value),
    whether a failsafe holds, the leg's state ("none", "planning", "flying", "gave_up") and
    whether the current step is the take-off."""
    if phase == "paused":
        return PlannerState.PAUSED
    if phase == "handed_over":
        return PlannerState.HANDED_OVER
    if phase in ("finished", "goal_held"):
        return PlannerState.FINISHED
    if phase not in ("active", "goal"):
        return PlannerState.IDLE
    if failsafe:
        return PlannerState.FAILSAFE
    if leg == "gave_up":
        return PlannerState.GAVE_UP
    if leg == "planning":
        return PlannerState.PLANNING
    if takeoff:
        return PlannerState.TAKEOFF
    return PlannerState.FLYING


def next_send_s(due_s: float, now: float, period_s: float) -> float:
    """When to send next after sending at `now` what was due at `due_s`: on the grid of
    periods, or a period from now when more than half a period behind it (after the link
    came up late, or a stall): never a burst to catch up, never two sends closer than half
    a period."""
    following = due_s + period_s
    return following if following - now >= period_s / 2 else now + period_s


def _known(value: float | None, cap: float = math.inf) -> float:
    if value is None or math.isnan(value):
        return UNKNOWN
    return min(max(value, 0.0), cap)


def values_of(state: GcsState) -> dict[str, float]:
    """Name -> value, as sent (names of at most 10 characters)."""
    return {
        "AVD_CLEAR": _known(state.clearance_m, CLEARANCE_REACH_M),
        "AVD_STATE": float(state.state),
        "AVD_SPDCAP": _known(state.speed_cap_m_s, 100.0),
        "AVD_CAPWHY": float(state.cap_reason),
        "AVD_MAPAGE": _known(state.map_age_s, 3600.0),
    }


def named_value_messages(state: GcsState, time_boot_ms: int) -> list[MAVLinkMessage]:
    """One NAMED_VALUE_FLOAT per value; send them with `CompanionSession.send`."""
    boot = int(time_boot_ms) & 0xFFFFFFFF
    return [mavlink.MAVLink_named_value_float_message(boot, name.encode("ascii"), value)
            for name, value in values_of(state).items()]


def _check_names() -> None:
    """Fail at import, not on the link, if a name will not fit."""
    for name in values_of(GcsState(None, PlannerState.IDLE, None, CapReason.MISSION, None)):
        if len(name) > _NAME_LEN:
            raise ValueError(f"NAMED_VALUE_FLOAT name {name!r} is over {_NAME_LEN} characters")


_check_names()
