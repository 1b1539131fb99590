"""The mission's step machine: fly the autopilot's mission in GUIDED, one step at a time,
pausing whenever the pilot takes over.

It decides what the mission does: when to start, what each item does (a take-off, a
waypoint's leg, a landing or return handed to the autopilot), when to pause and resume and
when to stop streaming. Each leg is flown by a LegFlight (avoidd.mission.leg_flight), which
turns planning results into setpoints. Everything reaches the vehicle through an
`AutopilotPort` (the MAVLink session), so tests can drive it with no link at all.
"""

from __future__ import annotations

import math
from enum import Enum

from avoidd.geo import GeoPoint, geo_to_ned
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.commands import CommandOutcome
from avoidd.mavlink.copter import CopterMode, mode_name
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mavlink.vehicle_state import VehicleState
from avoidd.mission.gcs_goal import GoalWatch, WatchedPort, check_goal
from avoidd.mission.leg_flight import LegFlight
from avoidd.mission.ports import INFO, WARNING, AutopilotPort, FlightObserver, has_pose
from avoidd.mission.settings import SequencerSettings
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
from avoidd.planning.service import PlanningPort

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


class Phase(Enum):
    IDLE = "idle"  # no mission, or waiting for armed + GUIDED
    ACTIVE = "active"  # streaming setpoints
    PAUSED = "paused"  # the pilot left GUIDED; resumes on GUIDED
    HANDED_OVER = "handed_over"  # we asked for LAND or RTL: the autopilot finishes the flight
    FINISHED = "finished"
    GOAL = "goal"  # flying to a goal set from the GCS map (avoidd.mission.gcs_goal)
    GOAL_HELD = "goal_held"  # at that goal, or holding after refusing one


_FLYING = (Phase.ACTIVE, Phase.GOAL)  # phases that stream setpoints
GOAL_SEQ = 0  # the "item" a GCS goal's leg reports as (item 0 is home, never a leg)


class MissionSequencer:
    def __init__(self, settings: SequencerSettings, planning: PlanningPort,
                 port: AutopilotPort, observer: FlightObserver | None = None) -> None:
        """`observer`: told what planning did in flight (the simulator's reports)."""
        self.settings = settings
        self.goals = GoalWatch(settings.max_accel_m_s2)
        self.port = port = WatchedPort(port, self.goals)
        self.flight = LegFlight(settings, planning, port, observer)
        self.goal: NED | None = None  # the GCS's goal, in phase GOAL
        self.phase = Phase.IDLE
        self.items: tuple[MissionItem, ...] = ()
        self.steps: list[Step] = []
        self.index = 0
        self._frame: Frame | None = None
        self._takeoff_sent = False
        self._last_tick_s: float | None = None
        self._retry_takeoff_s = 0.0
        self._takeoff_refused: CommandOutcome | None = None
        self._refused = False  # the mission cannot be flown; told once, until it changes
        self._shown: int | None = None  # the step last made the autopilot's current item
        self._pose_lost_told = False
        self._disarm_told = False
        self._built = False  # steps made (or the mission refused) for this mission version
        self._home_ned: NED | None = None
        self._autopilot_fence: tuple[float | None, float | None] = (None, None)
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
        self.flight.new_mission()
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

    def on_guided_target(self, point: GeoPoint, state: VehicleState, now: float) -> None:
        """The autopilot reports its guided target (POSITION_TARGET_GLOBAL_INT). One set from
        the GCS map, which the autopilot would fly straight, becomes a leg planned and flown
        with avoidance; one out of bounds is refused in one line and the vehicle holds. A
        goal interrupts the mission, which resumes when GUIDED is selected again."""
        if (state.mode != CopterMode.GUIDED or not state.armed or state.origin is None
                or state.home is None or not has_pose(state)):
            return
        pos = state.position.value  # type: ignore[union-attr]
        origin = state.origin.value
        goal = self.goals.reported(geo_to_ned(origin, point), pos.ned, pos.velocity, now)
        if goal is None:
            return
        home = geo_to_ned(origin, state.home.value.geo)
        where = f"{point.lat_deg:.6f} {point.lon_deg:.6f} at {home[2] - goal[2]:.1f} m"
        if state.landed:
            self.port.statustext(f"goal from GCS ignored, on the ground: {where}", WARNING)
            return
        if self._home_ned is None:
            self._home_ned = home
            self._update_fence()
        why = check_goal(goal, pos.ned, self._bounds())
        interrupted = self.phase in (Phase.ACTIVE, Phase.PAUSED) and \
            self.index < len(self.steps)
        self._drop_leg()
        self._resume_pending, self._flap_told = None, False
        self.flight.send(Setpoint(pos.ned), now)  # stop its straight flight at once
        if why is not None:
            self.goal, self.phase = None, Phase.GOAL_HELD
            self.port.statustext(f"goal from GCS refused: {why}; holding", WARNING)
            return
        self.goal, self.phase = goal, Phase.GOAL
        self.port.statustext(f"goal from GCS: flying to {where}")
        if interrupted:
            self.port.statustext(f"mission paused at item {self._current_seq()}: select "
                                 "GUIDED again to resume it", WARNING)

    def _fly_goal(self, state: VehicleState, now: float, dt: float) -> None:
        if state.mode != CopterMode.GUIDED:
            if self.phase == Phase.GOAL:
                self.port.statustext(f"goal from GCS abandoned ({mode_name(state.mode or 0)})",
                                     WARNING)
            self.phase, self.goal = Phase.PAUSED, None
            self._drop_leg()
            self._resume_pending, self._flap_told = None, False
            return
        if self.phase != Phase.GOAL or self.goal is None or not has_pose(state):
            return
        if self.flight.fly_to(self.goal, state, now, dt, 0.0, GOAL_SEQ):
            self.phase = Phase.GOAL_HELD
            self._hold_when_finished(state, now)
            self.port.statustext("goal from GCS reached, holding")

    def stop(self, state: VehicleState, now: float) -> None:
        """Daemon shutdown: leave the vehicle holding where it is (position targets persist)."""
        if self.phase in _FLYING and state.mode == CopterMode.GUIDED and has_pose(state):
            here = state.position.value.ned  # type: ignore[union-attr]
            self.port.send_setpoint(Setpoint(here), now)
            self.port.statustext("stopping: holding position", WARNING)
        self.phase = Phase.IDLE

    @property
    def taking_off(self) -> bool:
        """The current step is the take-off (for the GCS's state)."""
        return self.phase == Phase.ACTIVE and self.index < len(self.steps) and \
            isinstance(self.steps[self.index], Takeoff)

    def planning_lost(self) -> None:
        """The planner restarted, or a failsafe hold ended: the current leg is planned anew
        from where the vehicle is, on fresh maps (its old path may rest on stale ones)."""
        self._drop_leg()

    def safe_hold(self, state: VehicleState, now: float, kind: str) -> None:
        """A failsafe (avoidd.safety.health): brake and hold, trusting neither the pose nor
        the map. "position": zero-velocity targets in GUIDED, which the autopilot brakes to
        and holds (and which GUID_TIMEOUT ends if we die); "brake": BRAKE mode, once, after
        which the pilot selects GUIDED to fly on (the mission pauses as for any mode)."""
        if self.phase not in _FLYING or state.mode != CopterMode.GUIDED or not state.armed:
            return
        self._drop_leg()
        self.flight.release_hold()
        if not state.landed:
            # The hold replaces the autopilot's own take-off climb, if one was on: the rest
            # of the climb is flown as a leg afterwards (ArduPilot takes off only once), or
            # the take-off step would wait for that climb for ever.
            self._takeoff_sent = False
        if kind == "brake":
            self.port.set_mode(CopterMode.BRAKE, now)
            return
        self.flight.send(Setpoint(None, (0.0, 0.0, 0.0)), now)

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
        if self.phase in (Phase.GOAL, Phase.GOAL_HELD):
            self._fly_goal(state, now, dt)
            return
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
            if not has_pose(state):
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
        if self._frame is None or not has_pose(state):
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
        self.goals.forget()
        self.goal = None
        if self.phase in (Phase.ACTIVE, Phase.HANDED_OVER, Phase.FINISHED, Phase.PAUSED,
                          Phase.GOAL, Phase.GOAL_HELD):
            if self.phase == Phase.HANDED_OVER:
                self.port.statustext("mission finished")
            self.phase = Phase.IDLE
        self.index = 0
        self._shown = None
        self._drop_leg()
        self._takeoff_sent = False
        self.flight.speed_m_s = self.settings.cruise_speed_m_s

    def set_autopilot_fence(self, radius_m: float | None, ceiling_m: float | None) -> None:
        """The autopilot's own fence (FENCE_* parameters), when it has one enabled: missions
        and setpoints stay inside it as well as inside ours. Applies from the next load."""
        self._autopilot_fence = (radius_m, ceiling_m)
        self._update_fence()

    def _update_fence(self) -> None:
        """Every setpoint the leg sends stays inside the bounds, once home is known."""
        if self._home_ned is not None:
            self.flight.fence = self._bounds()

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
        self._update_fence()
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
        self.flight.drop()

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
            if not self.flight.fly_to(goal, state, now, dt, step.hold_s, step.seq):
                self._show_progress(now)
                return False
            self.port.statustext(f"item {step.seq} reached")
        elif isinstance(step, Land):
            self._show_progress(now)
            if step.position is not None:
                here = state.position.value.ned  # type: ignore[union-attr]
                goal = self.flight.goal or (step.position[0], step.position[1], here[2])
                if not self.flight.fly_to(goal, state, now, dt, 0.0, step.seq):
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
        last = self.flight.last_setpoint
        yaw = last.yaw_rad if last is not None else None
        if has_pose(state):
            self.flight.send(Setpoint(state.position.value.ned, yaw_rad=yaw), now)  # type: ignore
        elif last is not None and last.position_ned is not None:
            self.flight.send(Setpoint(last.position_ned, yaw_rad=yaw), now)
        else:
            self.flight.send(Setpoint(None, (0.0, 0.0, 0.0)), now)

    def _instant(self, step: Skip | ChangeSpeed, tell: bool) -> None:
        if isinstance(step, Skip):
            if tell:
                self.port.statustext(f"item {step.seq} skipped: {step.reason}", WARNING)
        elif step.speed_m_s is not None:
            self.flight.speed_m_s = min(step.speed_m_s, self.settings.max_speed_m_s)
            if tell:
                self.port.statustext(f"speed {self.flight.speed_m_s:.1f} m/s")

    def _instant_done(self, run: list[Skip | ChangeSpeed]) -> None:
        """After a run of steps that ended at once: those not told, summed up in one line."""
        untold = run[_NOTICES:]
        if untold:
            skipped = sum(isinstance(s, Skip) for s in untold)
            what = f"{skipped} skipped" if skipped == len(untold) else \
                f"done ({skipped} skipped), speed {self.flight.speed_m_s:.1f} m/s"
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
        goal = self.flight.goal or (here[0], here[1], target_down)
        return self.flight.fly_to(goal, state, now, dt, 0.0, step.seq)

    def _waypoint_goal(self, step: Waypoint, state: VehicleState) -> NED:
        goal = self.flight.goal
        if goal is not None:
            return goal
        if step.keep_horizontal:
            here = state.position.value.ned  # type: ignore[union-attr]
            return (here[0], here[1], step.position[2])
        return step.position
