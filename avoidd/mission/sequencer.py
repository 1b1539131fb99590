"""Fly the autopilot's mission in GUIDED, one step at a time, pausing whenever the pilot
takes over.

This is the one place where vehicle behaviour is decided: when to start, what each item does,
what a planning failure means, and when to stop streaming. Everything reaches the vehicle
through an `AutopilotPort` (the MAVLink session), so tests can drive it with no link at all.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Protocol

from avoidd.geo import geo_to_ned
from avoidd.guidance.follower import Follower, make_follower
from avoidd.guidance.path_follower import FollowerLimits
from avoidd.guidance.velocity_targets import velocity_target
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.commands import CommandOutcome
from avoidd.mavlink.copter import CopterMode, mode_name
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mavlink.vehicle_state import VehicleState
from avoidd.mission.steps import (
    NED,
    Bounds,
    ChangeSpeed,
    Frame,
    Land,
    MissionError,
    ReturnToLaunch,
    Skip,
    Step,
    Takeoff,
    Waypoint,
    check_bounds,
    to_steps,
)
from avoidd.planning.replanner import FreeUpdate, PathUpdate, PlanFailed, Update
from avoidd.planning.service import PlanningPort

log = logging.getLogger(__name__)

WARNING = mavlink.MAV_SEVERITY_WARNING
INFO = mavlink.MAV_SEVERITY_INFO
_WAIT_NOTICE_S = 3.0
_REPEAT_NOTICE_S = 10.0
_FACE_MIN_M = 1.0  # nearer goals: no turn while holding (the heading would be noise)
# The leash (_Progress): closer by this counts as progress; a leg this much over its
# detour allowance gets this long to show progress.
_PROGRESS_M = 0.5
_DETOUR_SLACK_M = 5.0
_DETOUR_GRACE_S = 5.0
_TAKEOFF_RETRY_S = 2.0
# Notices per batch (items skipped at load, instantaneous items run in one tick): a mission of
# a thousand unflyable items must not flood a telemetry radio that also carries setpoints.
_NOTICES = 3
_OUR_COMMANDS = {mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_DO_SET_MODE}
# A disarm reported in the air is believed when the vehicle is on the ground (landed state),
# or low and still, or when it has been reported this long: plain UDP cannot tell a spoofed
# HEARTBEAT from the autopilot's, and one must not send the mission back to item 1.
DISARM_CONFIRM_S = 1.0
_LOW_M = 1.0  # above home
_STILL_M_S = 0.5
# GUIDED again after a pause resumes the mission only once it has held this long; leaving
# GUIDED pauses at once (stopping is the safe way, and the pilot's switch must act at once).
RESUME_STEADY_S = 1.0


# How the GCS hears that a leg was given up to the pilot (the suites end such a mission on it).
NO_WAY_FOUND = "no way found to item"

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
    mode: str = "smooth"  # smooth | thesis
    yaw_rate_deg_s: float = 90.0
    max_lead_m: float = 2.0
    latency_budget_m: float = 0.3  # metres flown per link round trip at most; 0 = no cap
    thesis_accept_m: float = 0.15
    retry_s: float = 1.0
    target: str = "position_velocity"  # position_velocity | velocity
    velocity_gain: float = 1.0  # 1/s, for target "velocity"
    max_detour: float = 4.0  # the leash: see _Progress
    no_progress_s: float = 30.0
    max_leg_m: float = 300.0  # a mission with a longer leg is refused
    ceiling_m: float = 30.0  # above home: planning.max_altitude_m; a mission above is refused
    fence_radius_m: float | None = None  # around home; bounds every setpoint too


@dataclass
class _Progress:
    """How a leg gets on toward its goal, for the leash on wandering: a leg that has got no
    closer by `_PROGRESS_M` for `no_progress_s`, or has flown `max_detour` times its
    straight length and got no closer for `_DETOUR_GRACE_S`, gives up (a planner that keeps
    finding paths through space that turns out blocked sweeps along walls for minutes)."""

    straight_m: float
    best_m: float
    best_s: float
    last: NED
    flown_m: float = 0.0

    def update(self, here: NED, goal: NED, now: float) -> None:
        self.flown_m += math.dist(here, self.last)
        self.last = here
        d = math.dist(here, goal)
        if d < self.best_m - _PROGRESS_M:
            self.best_m, self.best_s = d, now

    def lost(self, now: float, max_detour: float, no_progress_s: float) -> bool:
        stuck_s = now - self.best_s
        if stuck_s >= no_progress_s:
            return True
        return (self.flown_m > max_detour * self.straight_m + _DETOUR_SLACK_M
                and stuck_s >= _DETOUR_GRACE_S)


@dataclass
class _Leg:
    """The flight toward the current step's position."""

    goal: NED
    leg_id: int
    follower: Follower | None = None
    path_id: int = 0
    final: bool = False
    requested: bool = False
    asked_s: float = 0.0
    waiting_told: bool = False
    yielding: bool = False  # the last free limit stopped short of a mover's sweep
    reached_s: float | None = None
    progress: _Progress | None = None
    leashed: bool = False  # no way found: holding until the pilot or the mission says


@dataclass
class FlightLog:
    """What planning did in flight, for reports: paths flown and latencies (from the map
    that showed a block to the brake, and to the first setpoint of the new path)."""

    paths: list[tuple[float, tuple[NED, ...], str]] = field(default_factory=list)
    replans: int = 0
    failures: int = 0
    latencies_s: list[float] = field(default_factory=list)
    brake_latencies_s: list[float] = field(default_factory=list)
    brakes_s: list[float] = field(default_factory=list)  # when each brake came


class MissionSequencer:
    def __init__(self, settings: SequencerSettings, planning: PlanningPort,
                 port: AutopilotPort) -> None:
        self.settings = settings
        self.planning = planning
        self.port = port
        self.log = FlightLog()
        self._leg_ids = 0
        self._latency_from: float | None = None
        self._hold_at: NED | None = None
        self._last_failure_text = ""
        self._last_failure_told_s = -math.inf
        self.phase = Phase.IDLE
        self.items: tuple[MissionItem, ...] = ()
        self.steps: list[Step] = []
        self.index = 0
        self.speed_m_s = settings.cruise_speed_m_s
        self.link_rtt_s: float | None = None  # the companion's TIMESYNC round trip
        self._slow_link_told = False
        self._mover_cap_m_s = math.inf  # from planning: slower while movers are about
        self.last_setpoint: Setpoint | None = None
        self._frame: Frame | None = None
        self._leg: _Leg | None = None
        self._takeoff_sent = False
        self._last_tick_s: float | None = None
        self._retry_plan_s = 0.0
        self._retry_takeoff_s = 0.0
        self._takeoff_refused: CommandOutcome | None = None
        self._refused = False  # the mission cannot be flown; told once, until it changes
        self._shown: int | None = None  # the step last made the autopilot's current item
        self._pose_lost_told = False
        self._disarm_told = False
        self._built = False  # steps made (or the mission refused) for this mission version
        self._home_ned: NED | None = None
        self._autopilot_fence: tuple[float | None, float | None] = (None, None)
        self._fenced_told = False
        self._resume_pending: float | None = None  # since when GUIDED was seen, paused
        self._flap_told = False

    # -- inputs --------------------------------------------------------------------------------

    def on_mission(self, items: tuple[MissionItem, ...], changed: bool, now: float) -> None:
        if not changed and self.items:
            return
        had_mission = bool(self.steps)
        resume_seq = self._current_seq()
        self.items = items
        self.steps = []
        self._built = False
        self._fenced_told = False
        self._frame = None
        self._refused = False
        self._shown = None
        if had_mission and self.phase in (Phase.ACTIVE, Phase.PAUSED):
            self.port.statustext(f"mission changed: {max(len(items) - 1, 0)} items, "
                                 f"continuing at item {resume_seq}")
            self._drop_leg()  # re-plan the current item toward its new position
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
        if self.phase == Phase.ACTIVE and state.mode == CopterMode.GUIDED and _has_pose(state):
            here = state.position.value.ned  # type: ignore[union-attr]
            self.port.send_setpoint(Setpoint(here), now)
            self.port.statustext("stopping: holding position", WARNING)
        self.phase = Phase.IDLE

    def planning_lost(self) -> None:
        """The planner restarted, or a failsafe hold ended: the current leg is planned anew
        from where the vehicle is, on fresh maps (its old path may rest on stale ones)."""
        self._drop_leg()

    def safe_hold(self, state: VehicleState, now: float, kind: str) -> None:
        """A failsafe (avoidd.safety.health): brake and hold, trusting neither the pose nor
        the map. "position": zero-velocity targets in GUIDED, which the autopilot brakes to
        and holds (and which GUID_TIMEOUT ends if we die); "brake": BRAKE mode, once, after
        which the pilot selects GUIDED to fly on (the mission pauses as for any mode)."""
        if self.phase != Phase.ACTIVE or state.mode != CopterMode.GUIDED or not state.armed:
            return
        self._drop_leg()
        self._hold_at = None
        if kind == "brake":
            self.port.set_mode(CopterMode.BRAKE, now)
            return
        self._send(Setpoint(None, (0.0, 0.0, 0.0)), now)

    # -- the loop ------------------------------------------------------------------------------

    def tick(self, state: VehicleState, now: float) -> None:
        dt = 0.0 if self._last_tick_s is None else max(0.0, now - self._last_tick_s)
        self._last_tick_s = now
        self._ensure_steps(state)
        mode = state.mode
        if not state.armed:
            if self._disarm_believed(state, now):
                self._on_disarmed()
                return
        else:
            self._disarm_told = False
        if self.phase == Phase.HANDED_OVER or self.phase == Phase.FINISHED:
            return
        if self.phase == Phase.ACTIVE and mode != CopterMode.GUIDED:
            self.phase = Phase.PAUSED
            self._drop_leg()
            self._resume_pending, self._flap_told = None, False
            self.port.statustext(f"paused by pilot ({mode_name(mode or 0)}), "
                                 f"resume at item {self._current_seq()}", WARNING)
            return
        if self.phase == Phase.PAUSED and not self._steady_guided(state, now):
            return
        if self.phase in (Phase.IDLE, Phase.PAUSED):
            if not self._may_start(mode, now):
                return
            self._start()
            self._show_progress(now)
        if self.phase == Phase.ACTIVE and state.position is not None:
            if not _has_pose(state):
                # An EKF in trouble: no setpoint can be built from NaN (and none would be
                # sent); the autopilot keeps its last target meanwhile.
                if not self._pose_lost_told:
                    self._pose_lost_told = True
                    self.port.statustext("vehicle position not finite: waiting", WARNING)
                return
            self._pose_lost_told = False
            self._run(state, now, dt)

    def _disarm_believed(self, state: VehicleState, now: float) -> bool:
        """A reported disarm ends the flight's bookkeeping only if the vehicle agrees: on the
        ground, low and still, or disarmed for DISARM_CONFIRM_S. Until then the mission flies
        on (a disarmed autopilot ignores setpoints, so this costs nothing if it is true)."""
        if self.phase == Phase.IDLE or state.landed or self._low_and_still(state) or \
                now - state.armed_since_s >= DISARM_CONFIRM_S:
            return True
        if not self._disarm_told:
            self._disarm_told = True
            self.port.statustext("disarm in flight unconfirmed: ignored", WARNING)
        return False

    def _low_and_still(self, state: VehicleState) -> bool:
        if self._frame is None or not _has_pose(state):
            return False
        pos = state.position.value  # type: ignore[union-attr]
        above_home = self._home_down() - pos.down_m
        return above_home < _LOW_M and math.hypot(*pos.velocity) < _STILL_M_S

    def _steady_guided(self, state: VehicleState, now: float) -> bool:
        """While paused: True once GUIDED has held RESUME_STEADY_S (mode flapping, however
        it comes, resumes nothing); a GUIDED that began again is a flap, told once."""
        if state.mode != CopterMode.GUIDED:
            return True  # nothing to resume; _may_start says so
        if self._resume_pending is not None and self._resume_pending != state.mode_since_s \
                and not self._flap_told:
            self._flap_told = True
            self.port.statustext(f"mode flapping: resume after {RESUME_STEADY_S:.0f} s "
                                 "of GUIDED", WARNING)
        self._resume_pending = state.mode_since_s
        return now - state.mode_since_s >= RESUME_STEADY_S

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
        self._drop_leg()
        self._takeoff_sent = False
        self._shown = None  # the pilot may have moved the current item meanwhile
        self.port.statustext(f"mission {word} at item {self._current_seq()}")

    def _on_disarmed(self) -> None:
        if self.phase in (Phase.ACTIVE, Phase.HANDED_OVER, Phase.FINISHED, Phase.PAUSED):
            if self.phase == Phase.HANDED_OVER:
                self.port.statustext("mission finished")
            self.phase = Phase.IDLE
        self.index = 0
        self._shown = None
        self._drop_leg()
        self._takeoff_sent = False
        self.speed_m_s = self.settings.cruise_speed_m_s

    def set_autopilot_fence(self, radius_m: float | None, ceiling_m: float | None) -> None:
        """The autopilot's own fence (FENCE_* parameters), when it has one enabled: missions
        and setpoints stay inside it as well as inside ours. Applies from the next load."""
        self._autopilot_fence = (radius_m, ceiling_m)

    def _bounds(self) -> Bounds:
        assert self._home_ned is not None
        s, (ap_radius, ap_ceiling) = self.settings, self._autopilot_fence
        radii = [r for r in (s.fence_radius_m, ap_radius) if r is not None and r > 0]
        ceilings = [c for c in (s.ceiling_m, ap_ceiling) if c is not None and c > 0]
        return Bounds(self._home_ned, s.max_leg_m, min(ceilings),
                      min(radii) if radii else None)

    def _ensure_steps(self, state: VehicleState) -> None:
        """Steps for the mission, made once per mission version (said once, too)."""
        if (self._built or not self.items or state.origin is None or state.home is None):
            return
        self._built = True
        self._frame = Frame(state.origin.value, state.home.value.geo)
        self._home_ned = geo_to_ned(self._frame.origin, self._frame.home)
        try:
            steps = to_steps(self.items, self._frame)
            check_bounds(steps, self._bounds())
        except MissionError as err:
            self._refused = True
            self.port.statustext(f"mission refused: {err}", WARNING)
            return
        self.steps = steps
        skipped = [s for s in self.steps if isinstance(s, Skip)]
        note = f", {len(skipped)} will be skipped" if skipped else ""
        self.port.statustext(f"mission loaded: {len(self.steps)} items{note}")
        for step in skipped[:_NOTICES]:
            self.port.statustext(f"skipping item {step.seq}: {step.reason}", WARNING)
        if len(skipped) > _NOTICES:
            self.port.statustext(f"skipping {len(skipped) - _NOTICES} more items, up to item "
                                 f"{skipped[-1].seq}", WARNING)

    def _current_seq(self) -> int:
        if self.index < len(self.steps):
            return self.steps[self.index].seq
        return len(self.items)

    # -- steps ---------------------------------------------------------------------------------

    def _drop_leg(self) -> None:
        if self._leg is not None:
            self.planning.cancel()
        self._leg = None

    def _advance(self) -> None:
        self.index += 1
        self._drop_leg()
        self._takeoff_sent = False

    def _show_progress(self, now: float) -> None:
        """Make the autopilot's current item ours, so the GCS shows where the mission is
        (and AUTO, if the pilot selects it, would carry on from there). Once per step: the
        steps that end at once, however many, are passed over without a command each."""
        if self.index < len(self.steps) and self.index != self._shown:
            self._shown = self.index
            self.port.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
                              (self.steps[self.index].seq,), now)

    def _run(self, state: VehicleState, now: float, dt: float) -> None:
        # Steps that end at once (a skip, a speed change, a take-off already at its height)
        # run back to back in one tick, however many there are, with a few notices for them
        # all; the progress shown is the step the tick stops at.
        instant: list[Skip | ChangeSpeed] = []
        while self.phase == Phase.ACTIVE and self._run_step(state, now, dt, instant):
            pass

    def _run_step(self, state: VehicleState, now: float, dt: float,
                  instant: list[Skip | ChangeSpeed]) -> bool:
        """Run the current step; True when it ended and the next one may run now."""
        step = self.steps[self.index] if self.index < len(self.steps) else None
        if isinstance(step, (Skip, ChangeSpeed)):
            self._instant(step, tell=len(instant) < _NOTICES)
            instant.append(step)
            self._advance()
            return True
        if instant:
            self._instant_done(instant)
            instant.clear()
        if step is None:
            self.phase = Phase.FINISHED
            self._hold_when_finished(state, now)
            self.port.statustext("mission finished, holding position")
            return False
        if isinstance(step, Takeoff):
            if not self._takeoff(step, state, now, dt):
                self._show_progress(now)
                return False
        elif isinstance(step, Waypoint):
            goal = self._waypoint_goal(step, state)
            if not self._fly_to(goal, state, now, dt, step.hold_s):
                self._show_progress(now)
                return False
            self.port.statustext(f"item {step.seq} reached")
        elif isinstance(step, Land):
            self._show_progress(now)
            if step.position is not None:
                here = state.position.value.ned  # type: ignore[union-attr]
                goal = (step.position[0], step.position[1], here[2])
                if self._leg is not None:
                    goal = self._leg.goal
                if not self._fly_to(goal, state, now, dt, 0.0):
                    return False
            self._hand_over(CopterMode.LAND, step.seq, "landing", now)
            return False
        elif isinstance(step, ReturnToLaunch):
            self._show_progress(now)
            self._hand_over(CopterMode.RTL, step.seq, "returning to launch", now)
            return False
        self._advance()
        return True

    def _hold_when_finished(self, state: VehicleState, now: float) -> None:
        """No setpoint follows the last, so the last must hold: a position target where the
        vehicle is, with no velocity (a path's target may lie ahead with a feed-forward
        that ArduPilot flies on until GUID_TIMEOUT, and a velocity target flies on), for
        every target kind; a mission that ends or is emptied mid-leg stops there."""
        last = self.last_setpoint
        yaw = last.yaw_rad if last is not None else None
        if _has_pose(state):
            self._send(Setpoint(state.position.value.ned, yaw_rad=yaw), now)  # type: ignore
        elif last is not None and last.position_ned is not None:
            self._send(Setpoint(last.position_ned, yaw_rad=yaw), now)
        else:
            self._send(Setpoint(None, (0.0, 0.0, 0.0)), now)

    def _instant(self, step: Skip | ChangeSpeed, tell: bool) -> None:
        if isinstance(step, Skip):
            if tell:
                self.port.statustext(f"item {step.seq} skipped: {step.reason}", WARNING)
        elif step.speed_m_s is not None:
            self.speed_m_s = min(step.speed_m_s, self.settings.max_speed_m_s)
            if tell:
                self.port.statustext(f"speed {self.speed_m_s:.1f} m/s")

    def _instant_done(self, run: list[Skip | ChangeSpeed]) -> None:
        """After a run of steps that ended at once: those not told, summed up in one line."""
        untold = run[_NOTICES:]
        if untold:
            skipped = sum(isinstance(s, Skip) for s in untold)
            what = f"{skipped} skipped" if skipped == len(untold) else \
                f"done ({skipped} skipped), speed {self.speed_m_s:.1f} m/s"
            self.port.statustext(f"{len(untold)} more items up to item {untold[-1].seq} {what}",
                                 WARNING if skipped else INFO)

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
        """Stream setpoints toward `goal` along the planned path; True once reached and held
        for `hold_s`. Without a path the vehicle holds: it never flies where no plan says
        the space is free."""
        here = state.position.value.ned  # type: ignore[union-attr]
        leg = self._leg
        if leg is None or leg.goal != goal:
            self._leg_ids += 1
            leg = self._leg = _Leg(goal, self._leg_ids)
            d = math.dist(here, goal)
            leg.progress = _Progress(straight_m=d, best_m=d, best_s=now, last=here)
        if leg.leashed:
            self._hold(here, now)
            return False
        assert leg.progress is not None
        leg.progress.update(here, goal, now)
        if leg.reached_s is None and leg.progress.lost(now, self.settings.max_detour,
                                                       self.settings.no_progress_s):
            self._give_up(leg, here, now)
            return False
        for update in self.planning.poll(now):
            self._apply(update, leg, state, now)
        if leg.follower is None:
            self._wait_for_path(leg, here, now)
            return False
        self._tell_link_speed()
        speed = self._flight_speed()
        leg.follower.set_speed(speed)
        sp = leg.follower.step(here, dt)
        self._send(sp, now, from_path=True, here=here, speed_m_s=speed)
        velocity = state.position.value.velocity  # type: ignore[union-attr]
        self.planning.progress(sp.position_ned, here, velocity, now)
        if leg.reached_s is None:
            if leg.final and leg.follower.done and \
                    math.dist(here, leg.follower.path.goal) <= self.settings.acceptance_radius_m:
                leg.reached_s = now
            else:
                return False
        return now - leg.reached_s >= hold_s

    def _flight_speed(self) -> float:
        """The speed asked for, capped on a slow link: every pose arrives late and every
        setpoint acts late, so the vehicle is a round trip further on than anything the
        daemon sees or sends assumes; `latency_budget_m` bounds that distance."""
        return min(self.speed_m_s, self._link_cap_m_s(), self._mover_cap_m_s)

    def _link_cap_m_s(self) -> float:
        budget, rtt = self.settings.latency_budget_m, self.link_rtt_s
        return math.inf if budget <= 0 or rtt is None or rtt <= 0 else budget / rtt

    def _tell_link_speed(self) -> None:
        """The GCS hears when the slow-link cap starts and ends to bind, once each."""
        cap = self._link_cap_m_s()
        slow = cap < self.speed_m_s
        if slow != self._slow_link_told:
            self._slow_link_told = slow
            self.port.statustext(f"slow link ({self.link_rtt_s:.2f} s round trip): speed "
                                 f"{cap:.1f} m/s" if slow else "link fast again: full speed",
                                 WARNING)

    def _wait_for_path(self, leg: _Leg, here: NED, now: float) -> None:
        self._hold(here, now, face=leg.goal)
        if not leg.requested and now >= self._retry_plan_s:
            self.planning.request(leg.leg_id, here, leg.goal, now)
            leg.requested, leg.asked_s = True, now
        elif leg.requested and not leg.waiting_told and now - leg.asked_s > _WAIT_NOTICE_S:
            leg.waiting_told = True
            self.port.statustext("waiting for the map to plan a path: holding", WARNING)

    def _apply(self, update: Update, leg: _Leg, state: VehicleState, now: float) -> None:
        """Planning results, in the only place that turns them into vehicle behaviour."""
        if update.leg_id != leg.leg_id:
            return
        if isinstance(update, PathUpdate | FreeUpdate):
            self._mover_cap_m_s = update.speed_cap_m_s
        if isinstance(update, PathUpdate):
            if update.reason in ("blocked", "strayed", "escape"):
                self.log.replans += 1
                self._latency_from = update.map_t_s
            self.log.paths.append((now, update.path.points, update.reason))
            start_near = self.last_setpoint.position_ned if self.last_setpoint else None
            if start_near is None and _has_pose(state):  # after a failsafe hold
                start_near = state.position.value.ned  # type: ignore[union-attr]
            yaw = state.attitude.value.yaw_rad if state.attitude else None
            yaw = yaw if yaw is not None and math.isfinite(yaw) else None
            velocity = state.position.value.velocity  # type: ignore[union-attr]
            limits = FollowerLimits(self._flight_speed(), self.settings.max_accel_m_s2,
                                    self.settings.max_lead_m, self.settings.yaw_rate_deg_s)
            leg.follower = make_follower(update.path, self.settings.mode, limits, yaw, velocity,
                                         start_near=start_near,
                                         accept_m=self.settings.thesis_accept_m)
            leg.follower.set_free_limit(update.seen_free_m)
            leg.path_id, leg.final, leg.reached_s = update.path_id, update.final, None
        elif isinstance(update, FreeUpdate):
            if update.path_id != leg.path_id or leg.follower is None:
                return
            if update.blocked or (update.yielding and not leg.yielding):
                self.log.brake_latencies_s.append(now - update.map_t_s)
                self.log.brakes_s.append(now)
            leg.yielding = update.yielding
            if update.blocked and self.settings.mode == "thesis":
                leg.follower = None  # the thesis's method: hover while the planner works
                return
            leg.follower.set_free_limit(update.seen_free_m)
        elif isinstance(update, PlanFailed):
            here = state.position.value.ned  # type: ignore[union-attr]
            self._on_planning_failure(update, leg, here, now)

    def _on_planning_failure(self, failed: PlanFailed, leg: _Leg, here: NED,
                             now: float) -> None:
        """Every planner failure means the same: brake and hold, tell the pilot, retry."""
        self.log.failures += 1
        leg.follower = None
        leg.requested = False
        self._hold(here, now, face=leg.goal)
        self._retry_plan_s = now + self.settings.retry_s
        detail = f": {failed.failure.detail}" if failed.failure.detail else ""
        text = f"no path ({failed.failure.kind}){detail}: holding"
        # Retries fail the same way once a second: the pilot hears it again only when it
        # changes or every _REPEAT_NOTICE_S, not in a flood that hides everything else.
        if text != self._last_failure_text or now - self._last_failure_told_s >= \
                _REPEAT_NOTICE_S:
            self.port.statustext(text, WARNING)
            self._last_failure_text, self._last_failure_told_s = text, now

    def _give_up(self, leg: _Leg, here: NED, now: float) -> None:
        """The leash (see _Progress): hold and tell the pilot, who decides (a mode change
        and GUIDED again retries the item, a changed mission flies the new one)."""
        leg.leashed = True
        leg.follower = None
        self.planning.cancel()
        self._hold(here, now)
        self.port.statustext(f"{NO_WAY_FOUND} {self._current_seq()}: holding", WARNING)

    def _hold(self, here: NED, now: float, face: NED | None = None) -> None:
        """Hold where the vehicle is when the hold begins (its last target may lie toward
        what blocked the path), and keep that point while holding, so it does not creep.
        Waiting for a path, it turns in place to `face` the goal: the camera then sees the
        way the next path must take (a path fails most often on what it has not seen, and
        a vehicle that braked on a path back is looking the wrong way)."""
        if self._hold_at is None:
            self._hold_at = here
        yaw = None
        if face is not None and math.hypot(face[0] - self._hold_at[0],
                                           face[1] - self._hold_at[1]) > _FACE_MIN_M:
            yaw = math.atan2(face[1] - self._hold_at[1], face[0] - self._hold_at[0])
        self._send(Setpoint(self._hold_at, yaw_rad=yaw), now)

    def _send(self, sp: Setpoint, now: float, from_path: bool = False,
              here: NED | None = None, speed_m_s: float | None = None) -> None:
        """`from_path`: `sp` follows the path, made for the vehicle at `here` at the speed
        in force. With target "velocity" it goes out as a velocity toward the path (which
        ArduPilot's simple avoidance limits), no faster horizontally than that speed: a
        correction must not undo a slow link's cap. `last_setpoint` keeps the path's
        reference position, where a replanned path starts. Every position sent stays inside
        the fence (`_fenced`)."""
        sp = self._fenced(sp)
        self.last_setpoint = sp
        if from_path:
            self._hold_at = None
            if self._latency_from is not None:
                self.log.latencies_s.append(now - self._latency_from)
                self._latency_from = None
            if self.settings.target == "velocity" and here is not None:
                limit = self.settings.max_speed_m_s
                if speed_m_s is not None:
                    limit = min(limit, speed_m_s)
                sp = velocity_target(sp, here, self.settings.velocity_gain, limit)
        self.port.send_setpoint(sp, now)


    def _fenced(self, sp: Setpoint) -> Setpoint:
        """`sp` with its position moved inside the fence (radius and ceiling around home),
        told to the GCS once per mission; a velocity toward it follows from the clamped
        reference, so every target kind stays inside."""
        pos = sp.position_ned
        if pos is None or self._home_ned is None or not all(map(math.isfinite, pos)):
            return sp
        bounds = self._bounds()
        home = self._home_ned
        north, east, down = pos
        top = home[2] - bounds.ceiling_m
        moved = down < top - 1e-6
        down = max(down, top)
        off = math.hypot(north - home[0], east - home[1])
        if bounds.radius_m is not None and off > bounds.radius_m:
            k = bounds.radius_m / off
            north, east = home[0] + (north - home[0]) * k, home[1] + (east - home[1]) * k
            moved = True
        if not moved:
            return sp
        if not self._fenced_told:
            self._fenced_told = True
            self.port.statustext("setpoint held inside the fence", WARNING)
        velocity = None if sp.velocity_ned is None else (0.0, 0.0, 0.0)  # no push outward
        return replace(sp, position_ned=(north, east, down), velocity_ned=velocity)


def _has_pose(state: VehicleState) -> bool:
    """A finite position and velocity to fly from (LOCAL_POSITION_NED can carry NaN)."""
    if state.position is None:
        return False
    pos = state.position.value
    return all(math.isfinite(v) for v in (*pos.ned, *pos.velocity))
