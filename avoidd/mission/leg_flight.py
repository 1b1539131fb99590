"""Flying one leg of the mission toward its goal: asking for a path, applying what planning
answers to a follower, the speed it flies at (the mission's, capped on a slow link, on maps
that come late or slowly, and while movers are about), the setpoints streamed (inside the
fence; as velocities for target "velocity"), the hold while there is no path, and the leash
(avoidd.mission.leash).

`LegFlight._apply` is where planning results become vehicle behaviour (failures, of every
kind, in `_on_planning_failure`). Which leg to fly, and what the mission does once it is
reached, is the step machine's (avoidd.mission.sequencer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from avoidd.geometry import NED
from avoidd.guidance.follower import Follower, make_follower
from avoidd.guidance.path_follower import FollowerLimits
from avoidd.guidance.velocity_targets import velocity_target
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mavlink.vehicle_state import VehicleState
from avoidd.mission.leash import Progress
from avoidd.mission.map_cap import MapPace, map_speed_cap, range_speed_cap
from avoidd.mission.ports import WARNING, AutopilotPort, FlightObserver, has_pose
from avoidd.mission.settings import SequencerSettings
from avoidd.mission.steps import Bounds
from avoidd.planning.replanner import FreeUpdate, PathUpdate, PlanFailed, Update
from avoidd.planning.service import PlanningPort

_WAIT_NOTICE_S = 3.0
_REPEAT_NOTICE_S = 10.0
_FACE_MIN_M = 1.0  # nearer goals: no turn while holding (the heading would be noise)
_ON_TIME_MARGIN = 1.2  # maps keep time again once the budget allows this much more speed
# Paths that replace one that could not be flown on: their latency is measured.
REPLAN_REASONS = ("blocked", "strayed", "escape")

# How the GCS hears that a leg was given up to the pilot (the suites end such a mission on it).
NO_WAY_FOUND = "no way found to item"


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
    progress: Progress | None = None
    leashed: bool = False  # no way found: holding until the pilot or the mission says


class LegFlight:
    """One leg at a time, toward the goal `fly_to` is given; a new goal starts a new leg.

    `speed_m_s` is the mission's speed (its step machine sets it), `link_rtt_s` the
    companion's TIMESYNC round trip and `fence` the bounds every setpoint stays inside
    (None until home is known)."""

    def __init__(self, settings: SequencerSettings, planning: PlanningPort,
                 port: AutopilotPort, observer: FlightObserver | None = None) -> None:
        self.settings = settings
        self.planning = planning
        self.port = port
        self.observer = observer
        self.speed_m_s = settings.cruise_speed_m_s
        self.link_rtt_s: float | None = None
        self.fence: Bounds | None = None
        self.last_setpoint: Setpoint | None = None
        self._leg: _Leg | None = None
        self._leg_ids = 0
        self._latency_from: float | None = None
        self._hold_at: NED | None = None
        self._last_failure_text = ""
        self._last_failure_told_s = -math.inf
        self._slow_link_told = False
        self._slow_map_told = False
        self._map_pace: MapPace | None = None  # the newest map planning acted on
        self._mover_cap_m_s = math.inf  # from planning: slower while movers are about
        self._retry_plan_s = 0.0
        self._fenced_told = False

    @property
    def goal(self) -> NED | None:
        """The current leg's goal, None between legs."""
        return self._leg.goal if self._leg is not None else None

    def speed_limit(self, now: float) -> tuple[float, str]:
        """The speed a leg flies at now and what sets it (for the GCS): "mission" (its own
        speed), or the cap that binds, "link", "maps", "movers" or "range"; a tie is the
        mission's."""
        caps = {"mission": self.speed_m_s, "link": self._link_cap_m_s(),
                "maps": self._map_cap_m_s(now), "movers": self._mover_cap_m_s,
                "range": self._range_cap_m_s(now)}
        reason = min(caps, key=lambda k: caps[k])
        return caps[reason], reason

    @property
    def leg_state(self) -> str:
        """"none" between legs, "planning" while it holds for a path, "flying" a path, or
        "gave_up" (the leash: no way found)."""
        leg = self._leg
        if leg is None:
            return "none"
        if leg.leashed:
            return "gave_up"
        return "planning" if leg.follower is None else "flying"
    @property
    def path(self) -> tuple[NED, ...] | None:
        """The points of the path being flown (None: none, as while holding for one)."""
        leg = self._leg
        return None if leg is None or leg.follower is None else leg.follower.path.points

    @property
    def holding_at(self) -> NED | None:
        """Where the vehicle holds (no path, or a failsafe hold), None while it flies on."""
        return self._hold_at

    def drop(self) -> None:
        """End the leg (its planning too); the next `fly_to` plans anew from where it is."""
        if self._leg is not None:
            self.planning.cancel()
        self._leg = None

    def release_hold(self) -> None:
        """The next hold begins where the vehicle is then, not where the last one was."""
        self._hold_at = None

    def new_mission(self) -> None:
        """A setpoint held inside the fence is told once per mission."""
        self._fenced_told = False

    def fly_to(self, goal: NED, state: VehicleState, now: float, dt: float, hold_s: float,
               seq: int) -> bool:
        """Stream setpoints toward `goal` (mission item `seq`, 0 for a goal from the GCS map)
        along the planned path; True once reached and held for `hold_s`. Without a path the
        vehicle holds: it never flies where no plan says the space is free."""
        here = state.position.value.ned  # type: ignore[union-attr]
        leg = self._leg
        if leg is None or leg.goal != goal:
            self._leg_ids += 1
            leg = self._leg = _Leg(goal, self._leg_ids)
            d = math.dist(here, goal)
            leg.progress = Progress(straight_m=d, best_m=d, best_s=now, last=here)
        if leg.leashed:
            self._hold(here, now)
            return False
        assert leg.progress is not None
        # Flying a path slowed by its own maps is not being lost; waiting for a path is.
        held = leg.follower is not None and self._held_by_maps(now)
        leg.progress.update(here, goal, now, counts=not held)
        if leg.reached_s is None and leg.progress.lost(now, self.settings.max_detour,
                                                       self.settings.no_progress_s):
            self._give_up(leg, here, now, seq)
            return False
        for update in self.planning.poll(now):
            self._apply(update, leg, state, now)
        if leg.follower is None:
            self._wait_for_path(leg, here, now)
            return False
        self._tell_link_speed()
        self._tell_map_speed(now)
        speed = self._flight_speed(now)
        leg.follower.set_speed(speed)
        velocity = state.position.value.velocity  # type: ignore[union-attr]
        sp = leg.follower.step(here, dt, velocity)
        self.send(sp, now, from_path=True, here=here, speed_m_s=speed)
        self.planning.progress(sp.position_ned, here, velocity, now)
        if leg.reached_s is None:
            if leg.final and leg.follower.done and \
                    math.dist(here, leg.follower.path.goal) <= self.settings.acceptance_radius_m:
                leg.reached_s = now
            else:
                return False
        return now - leg.reached_s >= hold_s

    def _flight_speed(self, now: float) -> float:
        """The speed asked for, capped on a slow link: every pose arrives late and every
        setpoint acts late, so the vehicle is a round trip further on than anything the
        daemon sees or sends assumes; `latency_budget_m` bounds that distance. Capped too
        on maps that are old or far apart (`_map_cap_m_s`), while movers are about, and to
        what the camera can see (`_range_cap_m_s`)."""
        return min(self._speed_but_maps_m_s(now), self._map_cap_m_s(now))

    def _speed_but_maps_m_s(self, now: float) -> float:
        """The speed asked for under every cap but the maps' (the camera's range is one: a
        cruise it holds down is not maps coming late)."""
        return min(self.speed_m_s, self._link_cap_m_s(), self._mover_cap_m_s,
                   self._range_cap_m_s(now))

    def _held_by_maps(self, now: float) -> bool:
        """The map cap is what limits the speed now (maps slow or old: a starved CPU)."""
        return self._map_cap_m_s(now) < self._speed_but_maps_m_s(now)

    def _map_cap_m_s(self, now: float) -> float:
        """avoidd.mission.map_cap: the vehicle flies blind from the newest map's frame until
        the next map is acted on; a CPU short of time makes that long, and the speed falls
        with it instead of the failsafe holding. Thesis mode's stepper flies no speed."""
        pace = self._map_pace
        if pace is None or self.settings.mode == "thesis":
            return math.inf
        return map_speed_cap(pace.blind_s(now), pace.free_ahead_m, self.settings.map_budget_m,
                             self.settings.max_accel_m_s2)

    def _range_cap_m_s(self, now: float) -> float:
        """avoidd.mission.map_cap.range_speed_cap: blind from the newest map's frame until
        the next is acted on, then braked, the vehicle stops within what its camera can
        see (`camera_reach_m`). Thesis mode's stepper flies no speed."""
        if self.settings.mode == "thesis" or math.isinf(self.settings.camera_reach_m):
            return math.inf
        pace = self._map_pace
        blind = pace.blind_s(now) if pace is not None else 0.0
        return range_speed_cap(blind, self.settings.camera_reach_m, self.settings.max_accel_m_s2)

    def _note_map(self, update: PathUpdate | FreeUpdate, follower: Follower, now: float) -> None:
        """The map `update` was made on: its age is taken when it is first acted on (a path
        refined later from the same map is no older news), the space it saw free ahead
        from where the reference is now."""
        if update.seen_t_s is None:
            return
        s_now = follower.length_m - follower.remaining_m
        free = update.seen_free_m - s_now
        pace = self._map_pace
        if pace is not None and pace.seen_t_s == update.seen_t_s:
            self._map_pace = replace(pace, free_ahead_m=free)
            return
        self._map_pace = MapPace(seen_t_s=update.seen_t_s,
                                 age_s=max(0.0, now - update.seen_t_s),
                                 period_s=update.map_period_s or 0.0, free_ahead_m=free)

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

    def _tell_map_speed(self, now: float) -> None:
        """The GCS hears when maps come too late or slowly for the speed flown otherwise
        (the mission's, or a slow link's or the movers' cap), and when they keep time again,
        once each: when the budget binds (`map_budget_m`), not when only the space seen
        free ahead does (that is the follower's own braking short of unseen space, which a
        healthy flight does too). It hears of time again only with `_ON_TIME_MARGIN` to
        spare, so a pace near the limit is not a stream of notices."""
        pace = self._map_pace
        if pace is None or self.settings.mode == "thesis":
            return
        blind = pace.blind_s(now)
        by_budget = map_speed_cap(blind, math.inf, self.settings.map_budget_m,
                                  self.settings.max_accel_m_s2)
        others = self._speed_but_maps_m_s(now)
        if not self._slow_map_told and by_budget < others:
            self._slow_map_told = True
            self.port.statustext(f"maps slow ({blind:.2f} s blind): speed "
                                 f"{self._map_cap_m_s(now):.1f} m/s", WARNING)
        elif self._slow_map_told and by_budget >= _ON_TIME_MARGIN * others:
            self._slow_map_told = False
            self.port.statustext("maps on time again: full speed", WARNING)

    def _wait_for_path(self, leg: _Leg, here: NED, now: float) -> None:
        self._hold(here, now, face=leg.goal)
        if not leg.requested and now >= self._retry_plan_s:
            self.planning.request(leg.leg_id, here, leg.goal, now)
            leg.requested, leg.asked_s = True, now
        elif leg.requested and not leg.waiting_told and now - leg.asked_s > _WAIT_NOTICE_S:
            leg.waiting_told = True
            self.port.statustext("waiting for the map to plan a path: holding", WARNING)

    def _apply(self, update: Update, leg: _Leg, state: VehicleState, now: float) -> None:
        """Planning results become vehicle behaviour here: a path is flown, a free limit
        cuts it short (the brake), a failure holds (`_on_planning_failure`)."""
        if update.leg_id != leg.leg_id:
            return
        if isinstance(update, PathUpdate | FreeUpdate):
            # A cap that comes down below the vehicle's speed slows it: a brake for a mover.
            if update.speed_cap_m_s < min(self._mover_cap_m_s, _speed(state)) and \
                    update.map_t_s is not None and self.observer is not None:
                self.observer.on_brake(now, now - update.map_t_s)
            self._mover_cap_m_s = update.speed_cap_m_s
        if isinstance(update, PathUpdate):
            replan = update.reason in REPLAN_REASONS
            if replan:
                self._latency_from = update.map_t_s
            if self.observer is not None:
                self.observer.on_path(now, update.path.points, update.reason, replan)
            start_near = self.last_setpoint.position_ned if self.last_setpoint else None
            if start_near is None and has_pose(state):  # after a failsafe hold
                start_near = state.position.value.ned  # type: ignore[union-attr]
            yaw = state.attitude.value.yaw_rad if state.attitude else None
            yaw = yaw if yaw is not None and math.isfinite(yaw) else None
            velocity = state.position.value.velocity  # type: ignore[union-attr]
            limits = FollowerLimits(self._flight_speed(now), self.settings.max_accel_m_s2,
                                    self.settings.max_lead_m, self.settings.yaw_rate_deg_s,
                                    speed_excess_m_s=self.settings.speed_excess_m_s)
            leg.follower = make_follower(update.path, self.settings.mode, limits, yaw, velocity,
                                         start_near=start_near,
                                         accept_m=self.settings.thesis_accept_m)
            leg.follower.set_free_limit(update.seen_free_m)
            self._note_map(update, leg.follower, now)
            leg.path_id, leg.final, leg.reached_s = update.path_id, update.final, None
        elif isinstance(update, FreeUpdate):
            if update.path_id != leg.path_id or leg.follower is None:
                return
            if (update.blocked or (update.yielding and not leg.yielding)) and \
                    self.observer is not None:
                self.observer.on_brake(now, now - update.map_t_s)
            leg.yielding = update.yielding
            if update.blocked and self.settings.mode == "thesis":
                leg.follower = None  # the thesis's method: hover while the planner works
                return
            leg.follower.set_free_limit(update.seen_free_m)
            self._note_map(update, leg.follower, now)
        elif isinstance(update, PlanFailed):
            here = state.position.value.ned  # type: ignore[union-attr]
            self._on_planning_failure(update, leg, here, now)

    def _on_planning_failure(self, failed: PlanFailed, leg: _Leg, here: NED,
                             now: float) -> None:
        """Planning failures become vehicle behaviour here, and every kind means the same:
        brake and hold, tell the pilot (the kind's name and the detail), retry."""
        if self.observer is not None:
            self.observer.on_failure(now, failed)
        leg.follower = None
        leg.requested = False
        self._hold(here, now, face=leg.goal)
        self._retry_plan_s = now + self.settings.retry_s
        detail = f": {failed.failure.detail}" if failed.failure.detail else ""
        text = f"no path ({failed.failure.kind.value}){detail}: holding"
        # Retries fail the same way once a second: the pilot hears it again only when it
        # changes or every _REPEAT_NOTICE_S, not in a flood that hides everything else.
        if text != self._last_failure_text or now - self._last_failure_told_s >= \
                _REPEAT_NOTICE_S:
            self.port.statustext(text, WARNING)
            self._last_failure_text, self._last_failure_told_s = text, now

    def _give_up(self, leg: _Leg, here: NED, now: float, seq: int) -> None:
        """The leash (avoidd.mission.leash): hold and tell the pilot, who decides (a mode
        change and GUIDED again retries the item, a changed mission flies the new one)."""
        leg.leashed = True
        leg.follower = None
        self.planning.cancel()
        self._hold(here, now)
        # Item 0 is home, never a leg: seq 0 is a goal from the GCS map (gcs_goal).
        where = f"{NO_WAY_FOUND} {seq}" if seq > 0 else "no way found to the goal from GCS"
        self.port.statustext(f"{where}: holding", WARNING)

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
        self.send(Setpoint(self._hold_at, yaw_rad=yaw), now)

    def send(self, sp: Setpoint, now: float, from_path: bool = False,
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
                if self.observer is not None:
                    self.observer.on_replan_flown(now - self._latency_from)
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
        bounds = self.fence
        if pos is None or bounds is None or not all(map(math.isfinite, pos)):
            return sp
        home = bounds.home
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


def _speed(state: VehicleState) -> float:
    """Horizontal speed, 0 without a position."""
    if not has_pose(state):
        return 0.0
    vn, ve, _ = state.position.value.velocity  # type: ignore[union-attr]
    return math.hypot(vn, ve)
