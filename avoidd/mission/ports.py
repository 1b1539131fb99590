"""What the mission flies through and reports to: the vehicle (`AutopilotPort`, the MAVLink
session in the daemon, a fake in tests) and, optionally, whoever keeps a record of the
flight (`FlightObserver`, the simulator's reports, a recording's events.jsonl; the daemon
keeps none in memory, so nothing grows for its life)."""

from __future__ import annotations

import math
from typing import Protocol

from avoidd.geometry import NED
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mavlink.vehicle_state import VehicleState
from avoidd.planning.replanner import PlanFailed

WARNING = mavlink.MAV_SEVERITY_WARNING
INFO = mavlink.MAV_SEVERITY_INFO


class AutopilotPort(Protocol):
    def set_mode(self, mode: int, now: float) -> None: ...
    def command(self, command: int, params: tuple[float, ...], now: float) -> None: ...
    def statustext(self, text: str, severity: int = INFO) -> None: ...
    def send_setpoint(self, sp: Setpoint, now: float) -> None: ...


class FlightObserver(Protocol):
    """What planning did in flight, as it happens: the paths flown and the latencies from
    the map that showed a block to the brake, and to the first setpoint of the new path."""

    def on_path(self, now: float, points: tuple[NED, ...], reason: str,
                replan: bool) -> None:
        """A path to fly; `replan`: it replaces one found blocked, strayed from, or one
        escaping a mover's way."""

    def on_replan_flown(self, latency_s: float) -> None:
        """The first setpoint of a replanned path went out, `latency_s` after the map that
        made it."""

    def on_brake(self, now: float, latency_s: float) -> None:
        """The path was cut short (blocked, or stopping short of a mover's way), `latency_s`
        after the map that showed it."""

    def on_failure(self, now: float, failed: PlanFailed) -> None:
        """Planning found no path."""

    def on_health(self, now: float, action: str, reasons: tuple[str, ...]) -> None:
        """The health verdict's reasons changed: `action` ("ok", "hold", "stop") and every
        reason, most severe first (the STATUSTEXT shows only as many as fit)."""


def has_pose(state: VehicleState) -> bool:
    """A finite position and velocity to fly from (LOCAL_POSITION_NED can carry NaN)."""
    if state.position is None:
        return False
    pos = state.position.value
    return all(math.isfinite(v) for v in (*pos.ned, *pos.velocity))
