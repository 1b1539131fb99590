"""Fly the autopilot's mission in GUIDED, one step at a time, pausing whenever the pilot
takes over.

This is the one place where vehicle behaviour is decided: when to start, what each item does,
what a planning failure means, and when to stop streaming. Everything reaches the vehicle
through an `AutopilotPort` (the MAVLink session), so tests can drive it with no link at all.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.commands import CommandOutcome
from avoidd.mavlink.copter import CopterMode, mode_name
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mavlink.vehicle_state import VehicleState
from avoidd.mission.items import MissionItem
from avoidd.mission.steps import (
    NED,
    ChangeSpeed,
    Frame,
    Land,
    ReturnToLaunch,
    Skip,
    Step,
    Takeoff,
    Waypoint,
    to_steps,
)
from avoidd.planning.base import Planner, PlanningFailure

log = logging.getLogger(__name__)

WARNING = mavlink.MAV_SEVERITY_WARNING
INFO = mavlink.MAV_SEVERITY_INFO
_PLAN_BUDGET_S = 0.5
_REPLAN_RETRY_S = 1.0
_TAKEOFF_RETRY_S = 2.0
_OUR_COMMANDS = {mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_DO_SET_MODE}


class AutopilotPort(Protocol):
    def set_mode(self, mode: int, now: float) -> None: ...
    def command(self, command: int, params: tuple[float, ...], now: float) -> None: ...
    def statustext(self, text: str, severity: int = INFO) -> None: ...
    def send_setpoint(self, sp: Setpoint, now: float) -> None: ...


class Phase(Enum):
    IDLE = "idle"  # no mission, or waiting for armed + GUIDED
    ACTIVE = "active"  # streaming setpoints
    PAUSED = "paused"  # the pilot left GUIDED; resumes on GUIDED
    HANDED_OVER = "handed_over"  # we asked for LAND or RTL: the autopilot finishes the flight
    FINISHED = "finished"


@dataclass(frozen=True)
class SequencerSettings:
    start_on_auto: bool = False
    acceptance_radius_m: float = 0.3
    cruise_speed_m_s: float = 3.0
    max_speed_m_s: float = 8.0
    max_accel_m_s2: float = 2.0
    takeoff_alt_tolerance_m: float = 0.3


@dataclass
class _Leg:
    """The flight toward the current step's position."""

    goal: NED
    follower: PathFollower | None = None
    reached_s: float | None = None


class MissionSequencer:
    def __init__(self, settings: SequencerSettings, planner: Planner, port: AutopilotPort) -> None:
        self.settings = settings
        self.planner = planner
        self.port = port
        self.phase = Phase.IDLE
        self.items: tuple[MissionItem, ...] = ()
        self.steps: list[Step] = []
        self.index = 0
        self.speed_m_s = settings.cruise_speed_m_s
        self.last_setpoint: Setpoint | None = None
        self._frame: Frame | None = None
        self._leg: _Leg | None = None
        self._takeoff_sent = False
        self._last_tick_s: float | None = None
        self._retry_plan_s = 0.0
        self._retry_takeoff_s = 0.0
        self._takeoff_refused: CommandOutcome | None = None

    # -- inputs --------------------------------------------------------------------------------

    def on_mission(self, items: tuple[MissionItem, ...], changed: bool, now: float) -> None:
        if not changed and self.items:
            return
        had_mission = bool(self.steps)
        resume_seq = self._current_seq()
        self.items = items
        self.steps = []
        self._frame = None
        if had_mission and self.phase in (Phase.ACTIVE, Phase.PAUSED):
            self.port.statustext(f"mission changed: {len(items) - 1} items, "
                                 f"continuing at item {resume_seq}")
            self._leg = None  # re-plan the current item toward its new position
        elif self.phase == Phase.FINISHED:
            self.phase = Phase.IDLE

    def on_command_done(self, outcome: CommandOutcome, now: float) -> None:
        """Outcomes of every command on the link; only those we sent concern the pilot."""
        if outcome.ok or outcome.command not in _OUR_COMMANDS:
            return
        if outcome.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            # A retried take-off is refused once the first one has lifted the vehicle off
            # (ArduPilot cannot take off twice): judge it in `_takeoff`, knowing if we fly.
            self._takeoff_refused = outcome
            return
        self.port.statustext(outcome.describe(), WARNING)

    def stop(self, state: VehicleState, now: float) -> None:
        """Daemon shutdown: leave the vehicle holding where it is (position targets persist)."""
        if self.phase == Phase.ACTIVE and state.mode == CopterMode.GUIDED and state.position:
            here = state.position.value.ned
            self.port.send_setpoint(Setpoint(here), now)
            self.port.statustext("stopping: holding position", WARNING)
        self.phase = Phase.IDLE

    # -- the loop ------------------------------------------------------------------------------

    def tick(self, state: VehicleState, now: float) -> None:
        dt = 0.0 if self._last_tick_s is None else max(0.0, now - self._last_tick_s)
        self._last_tick_s = now
        self._ensure_steps(state)
        mode = state.mode
        if not state.armed:
            self._on_disarmed()
            return
        if self.phase == Phase.HANDED_OVER or self.phase == Phase.FINISHED:
            return
        if self.phase == Phase.ACTIVE and mode != CopterMode.GUIDED:
            self.phase = Phase.PAUSED
            self._leg = None
            self.port.statustext(f"paused by pilot ({mode_name(mode or 0)}), "
                                 f"resume at item {self._current_seq()}", WARNING)
            return
        if self.phase in (Phase.IDLE, Phase.PAUSED):
            if not self._may_start(mode, now):
                return
            self._start()
            self._show_progress(now)
        if self.phase == Phase.ACTIVE and state.position is not None:
            self._run(state, now, dt)

    def _may_start(self, mode: int | None, now: float) -> bool:
        if not self.steps or self.index >= len(self.steps):
            return False
        if mode == CopterMode.AUTO and self.settings.start_on_auto:
            self.port.set_mode(CopterMode.GUIDED, now)
            return False
        return mode == CopterMode.GUIDED

    def _start(self) -> None:
        word = "resumed" if self.phase == Phase.PAUSED or self.index > 0 else "started"
        self.phase = Phase.ACTIVE
        self._leg = None
        self._takeoff_sent = False
        self.port.statustext(f"mission {word} at item {self._current_seq()}")

    def _on_disarmed(self) -> None:
        if self.phase in (Phase.ACTIVE, Phase.HANDED_OVER, Phase.FINISHED, Phase.PAUSED):
            if self.phase == Phase.HANDED_OVER:
                self.port.statustext("mission finished")
            self.phase = Phase.IDLE
        self.index = 0
        self._leg = None
        self._takeoff_sent = False
        self.speed_m_s = self.settings.cruise_speed_m_s

    def _ensure_steps(self, state: VehicleState) -> None:
        if self.steps or not self.items or state.origin is None or state.home is None:
            return
        self._frame = Frame(state.origin.value, state.home.value.geo)
        self.steps = to_steps(self.items, self._frame)
        skipped = sum(isinstance(s, Skip) for s in self.steps)
        note = f", {skipped} will be skipped" if skipped else ""
        self.port.statustext(f"mission loaded: {len(self.steps)} items{note}")
        for step in self.steps:
            if isinstance(step, Skip):
                self.port.statustext(f"skipping item {step.seq}: {step.reason}", WARNING)

    def _current_seq(self) -> int:
        if self.index < len(self.steps):
            return self.steps[self.index].seq
        return len(self.items)

    # -- steps ---------------------------------------------------------------------------------

    def _advance(self, now: float) -> None:
        self.index += 1
        self._leg = None
        self._takeoff_sent = False
        self._show_progress(now)

    def _show_progress(self, now: float) -> None:
        """Make the autopilot's current item ours, so the GCS shows where the mission is
        (and AUTO, if the pilot selects it, would carry on from there)."""
        if self.index < len(self.steps):
            self.port.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
                              (self.steps[self.index].seq,), now)

    def _run(self, state: VehicleState, now: float, dt: float) -> None:
        # Instantaneous steps run back to back in one tick; a flying step returns.
        while self.phase == Phase.ACTIVE:
            if self.index >= len(self.steps):
                self.phase = Phase.FINISHED
                self.port.statustext("mission finished, holding position")
                return
            step = self.steps[self.index]
            if isinstance(step, Skip):
                self.port.statustext(f"item {step.seq} skipped: {step.reason}", WARNING)
                self._advance(now)
            elif isinstance(step, ChangeSpeed):
                if step.speed_m_s is not None:
                    self.speed_m_s = min(step.speed_m_s, self.settings.max_speed_m_s)
                    self.port.statustext(f"speed {self.speed_m_s:.1f} m/s")
                self._advance(now)
            elif isinstance(step, Takeoff):
                if not self._takeoff(step, state, now, dt):
                    return
                self._advance(now)
            elif isinstance(step, Waypoint):
                goal = self._waypoint_goal(step, state)
                if not self._fly_to(goal, state, now, dt, step.hold_s):
                    return
                self.port.statustext(f"item {step.seq} reached")
                self._advance(now)
            elif isinstance(step, Land):
                if step.position is not None:
                    here = state.position.value.ned  # type: ignore[union-attr]
                    goal = (step.position[0], step.position[1], here[2])
                    if self._leg is not None:
                        goal = self._leg.goal
                    if not self._fly_to(goal, state, now, dt, 0.0):
                        return
                self._hand_over(CopterMode.LAND, step.seq, "landing", now)
            elif isinstance(step, ReturnToLaunch):
                self._hand_over(CopterMode.RTL, step.seq, "returning to launch", now)

    def _hand_over(self, mode: CopterMode, seq: int, what: str, now: float) -> None:
        self.port.set_mode(mode, now)
        self.port.statustext(f"item {seq}: {what}")
        self.phase = Phase.HANDED_OVER
        self.index = len(self.steps)

    def _home_down(self) -> float:
        assert self._frame is not None
        return self._frame.origin.alt_m - self._frame.home.alt_m

    def _takeoff(self, step: Takeoff, state: VehicleState, now: float, dt: float) -> bool:
        """True once at the take-off altitude."""
        target_down = self._home_down() - step.altitude_m
        here = state.position.value.ned  # type: ignore[union-attr]
        if abs(here[2] - target_down) <= self.settings.takeoff_alt_tolerance_m:
            return True
        refused, self._takeoff_refused = self._takeoff_refused, None
        if state.landed:
            if refused is not None:
                self.port.statustext(refused.describe(), WARNING)
                self._takeoff_sent = False
            if not self._takeoff_sent and now >= self._retry_takeoff_s:
                # ArduPilot lifts off in GUIDED only on MAV_CMD_NAV_TAKEOFF (param7: metres
                # above home); setpoints are ignored on the ground.
                self.port.command(mavlink.MAV_CMD_NAV_TAKEOFF,
                                  (0, 0, 0, 0, 0, 0, step.altitude_m), now)
                self._takeoff_sent = True
                self._retry_takeoff_s = now + _TAKEOFF_RETRY_S
                self.port.statustext(f"item {step.seq}: take-off to {step.altitude_m:.1f} m")
            return False
        if self._takeoff_sent:
            return False  # the autopilot's own take-off is climbing; do not override it
        goal = self._leg.goal if self._leg else (here[0], here[1], target_down)
        return self._fly_to(goal, state, now, dt, 0.0)

    def _waypoint_goal(self, step: Waypoint, state: VehicleState) -> NED:
        if self._leg is not None:
            return self._leg.goal
        if step.keep_horizontal:
            here = state.position.value.ned  # type: ignore[union-attr]
            return (here[0], here[1], step.position[2])
        return step.position

    def _fly_to(self, goal: NED, state: VehicleState, now: float, dt: float,
                hold_s: float) -> bool:
        """Stream setpoints toward `goal`; True once reached and held for `hold_s`."""
        here = state.position.value.ned  # type: ignore[union-attr]
        leg = self._leg
        if leg is None or leg.goal != goal:
            leg = self._leg = _Leg(goal)
        if leg.follower is None:
            if now < self._retry_plan_s:
                self._hold(here, now)
                return False
            result = self.planner.plan(here, goal, None, now + _PLAN_BUDGET_S)
            if isinstance(result, PlanningFailure):
                self._on_planning_failure(result, here, now)
                return False
            yaw = state.attitude.value.yaw_rad if state.attitude else None
            limits = FollowerLimits(self.speed_m_s, self.settings.max_accel_m_s2)
            velocity = state.position.value.velocity  # type: ignore[union-attr]
            leg.follower = PathFollower(result, limits, yaw, velocity)
        leg.follower.set_speed(self.speed_m_s)
        sp = leg.follower.step(here, dt)
        self._send(sp, now)
        if leg.reached_s is None:
            if leg.follower.done and math.dist(here, goal) <= self.settings.acceptance_radius_m:
                leg.reached_s = now
            else:
                return False
        return now - leg.reached_s >= hold_s

    def _on_planning_failure(self, failure: PlanningFailure, here: NED, now: float) -> None:
        """Every planner failure means the same: hold here, tell the pilot, retry soon."""
        self._hold(here, now)
        self._retry_plan_s = now + _REPLAN_RETRY_S
        self.port.statustext(f"no path ({failure.kind}): holding", WARNING)

    def _hold(self, here: NED, now: float) -> None:
        hold_at = self.last_setpoint.position_ned if self.last_setpoint else here
        self._send(Setpoint(hold_at), now)

    def _send(self, sp: Setpoint, now: float) -> None:
        self.last_setpoint = sp
        self.port.send_setpoint(sp, now)
