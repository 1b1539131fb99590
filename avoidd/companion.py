"""The daemon's whole behaviour as one sans-I/O object: MAVLink bytes and `now` in, bytes out.

It wires the MAVLink session (protocol) to the mission sequencer (behaviour). The asyncio app
only pumps bytes and time through it; tests and the in-memory simulator drive it directly.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Protocol

from avoidd.cadence import Cadence
from avoidd.config import Config
from avoidd.gcs_state import (
    CapReason,
    GcsState,
    named_value_messages,
    next_send_s,
    planner_state,
)
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.fence import FENCE_PARAMS, autopilot_fence
from avoidd.mavlink.session import (
    CommandDone,
    CompanionSession,
    GuidedTarget,
    LinkLost,
    LinkUp,
    MissionDownloadFailed,
    MissionLoaded,
    ParamRequest,
    ParamValue,
    SessionSettings,
)
from avoidd.mission.ports import FlightObserver
from avoidd.mission.sequencer import MissionSequencer, Phase
from avoidd.perception.backstop import ObstacleSectors
from avoidd.perception.pose_ring import PoseSample
from avoidd.planning.service import InlinePlanning, PlanningPort
from avoidd.safety.health import (
    Action,
    Health,
    HealthInputs,
    HealthMonitor,
    assess,
)
from avoidd.safety.pose_jump import PoseJumpDetector
from avoidd.settings_from_config import (
    camera_expected,
    health_limits,
    make_replanner,
    planner_expected,
    sequencer_settings,
    session_settings,
)
from avoidd.tuning import TUNABLES, Tunable, by_name, decide_set, value_of

log = logging.getLogger(__name__)

WARNING = mavlink.MAV_SEVERITY_WARNING
INFO = mavlink.MAV_SEVERITY_INFO
_PARAM_REPEAT_S = 3.0  # the same refusal of a GCS's parameter is told once in this long
_RESTART_EVERY_S = 5.0  # a planner that will not come up is not restarted in a tight loop
# GUID_TIMEOUT as the README asks: the velocity feed-forward of the last position target
# moves it on for this long after a daemon dies (ArduPilot's default, 3 s, is 9 m at 3 m/s).
GUID_TIMEOUT_MAX_S = 0.5


class PoseSink(Protocol):
    """Where vehicle poses go for perception (a PoseRing shared with the worker process)."""

    autopilot_offset_s: float | None

    def write(self, sample: PoseSample) -> None: ...


class Companion:
    def __init__(self, config: Config, now: float, poses: PoseSink | None = None,
                 planning: PlanningPort | None = None,
                 session: SessionSettings | None = None,
                 observer: FlightObserver | None = None,
                 keep: Callable[[str, float], None] | None = None,
                 rebuild_planner: Callable[[Config], None] | None = None) -> None:
        """`planning`: where paths come from; inline (in this process) unless given, which
        suits tests and the in-memory simulator; the daemon passes its planner process.
        `session`: derived from `config` unless given (the daemon derives it before anything
        starts, so a bad signing key file stops start-up, and reads that file once).
        `observer`: told what planning did in flight (the simulator's reports keep it).
        `keep(key, value)`: keeps a value a GCS set (avoidd.params_file); None: not kept.
        `rebuild_planner(config)`: makes `planning` plan with a changed config; needed
        only for a `planning` given here (without it, such a change waits for a restart)."""
        self.config = config
        self.observer = observer
        self.session = CompanionSession(session or session_settings(config), now)
        if planning is None:
            inline = planning = InlinePlanning(make_replanner(config))
            rebuild_planner = rebuild_planner or (
                lambda cfg: inline.rebuild(make_replanner(cfg)))
        self.planning = planning
        self._keep = keep
        self._rebuild_planner = rebuild_planner
        self.sequencer = MissionSequencer(sequencer_settings(config), self.planning,
                                          self.session, observer)
        self.setpoint_period_s = 1.0 / config.guidance.setpoint_rate_hz
        self._next_tick_s = now
        self._news_left = False  # planning news the last tick did not collect
        self.last_tick_s: float | None = None
        self.poses = poses
        self._last_pose_ms: int | None = None
        self.pose_jumps = PoseJumpDetector(config.safety.pose_jump_m,
                                           max_gap_s=config.safety.pose_timeout_s)
        self._pose_jump_t_s: float | None = None
        self.health_limits = health_limits(config)
        self._camera_expected = camera_expected(config)
        self._planner_expected = planner_expected(config)
        self._monitor = HealthMonitor()
        self.health: Health | None = None
        self._frame_t_s: float | None = None
        self._frozen_since_s: float | None = None
        self._map_t_s: float | None = None
        self._frame_cadence = Cadence()  # a slow but steady stream is not a lost one
        self._map_cadence = Cadence()
        self._restart_after_s = -math.inf
        self._reselect: bool | None = None  # None until the first HEARTBEAT (see _first_look)
        self._clearance_m: float | None = None
        self._param_told = ("", -math.inf)  # the last parameter refusal told, and when
        rate = config.gcs.named_value_rate_hz
        self._values_period_s = math.inf if rate <= 0 else 1.0 / rate
        self._next_values_s = now
        self._values_linked = False  # the link was up at the last poll

    @property
    def link_up(self) -> bool:
        return self.session.link_up

    def receive(self, data: bytes, now: float) -> bool:
        """True when `data` held a frame of the autopilot's (the link pins its source)."""
        heard = self.session.receive(data, now)
        self._handle_events(now)
        self._new_pose(now)
        return heard

    def _new_pose(self, now: float) -> None:
        """Each new LOCAL_POSITION_NED is checked for a jump of the estimate, then goes with
        the latest attitude to perception, stamped on our clock via TIMESYNC (the stamp camera
        frames are matched against) and with the jump count, so the map restarts after one."""
        state = self.session.state
        if state.position is None:
            return
        pos = state.position.value
        if pos.time_boot_ms == self._last_pose_ms:
            return
        self._last_pose_ms = pos.time_boot_ms
        if self.pose_jumps.update(pos.time_boot_ms / 1000.0, pos.ned, pos.velocity):
            self._pose_jump_t_s = now
            log.warning("position estimate jumped %.1f m: hold, new map",
                        self.pose_jumps.last_jump_m)
        if self.poses is None or state.attitude is None:
            return
        t_s = self.session.timesync.to_local(pos.time_boot_ms)
        att = state.attitude.value
        self.poses.autopilot_offset_s = self.session.timesync.offset_s
        self.poses.write(PoseSample(now if t_s is None else t_s, pos.ned, att.roll_rad,
                                    att.pitch_rad, att.yaw_rad, self.pose_jumps.epoch))

    def poll(self, now: float) -> bytes:
        """Run the setpoint loop when due, or at once when planning has news (a new path
        must not wait for the next tick), and return the bytes to send. The next tick is
        never more than a period away: the daemon's tick loop sleeps until `next_deadline`
        and feeds the health check perception's news when it wakes."""
        due = now >= self._next_tick_s
        if due or (not self._news_left and self.planning.ready(now)):
            if due:
                self._next_tick_s = max(self._next_tick_s + self.setpoint_period_s, now)
            else:  # early: the next one a period after it, however many came early
                self._next_tick_s = now + self.setpoint_period_s
            self.last_tick_s = now
            self.sequencer.flight.link_rtt_s = self.session.timesync.rtt_s
            self._act(self._assess(now), now)
            # News this tick left waiting is not collected by ticking again (the sequencer
            # polls planning only while flying a leg): it waits for the next due tick.
            self._news_left = self.planning.ready(now)
        self._send_values(now)
        out = self.session.poll(now)
        self._handle_events(now)
        return out

    def _send_values(self, now: float) -> None:
        """The GCS's NAMED_VALUE_FLOATs (avoidd.gcs_state), once a period while linked; a
        link that comes up starts the periods anew, from its first send."""
        if not self.session.link_up:
            self._values_linked = False
            return
        if not self._values_linked:
            self._values_linked, self._next_values_s = True, now
        if now < self._next_values_s:
            return
        self._next_values_s = next_send_s(self._next_values_s, now, self._values_period_s)
        for msg in named_value_messages(self.gcs_state(now), self.session.boot_ms(now)):
            self.session.send(msg)

    def gcs_state(self, now: float) -> GcsState:
        """What avoidd is doing, as the GCS is told it."""
        flight = self.sequencer.flight
        speed, why = flight.speed_limit(now)
        failsafe = self.health is not None and self.health.action is Action.HOLD
        state = planner_state(self.sequencer.phase.value, failsafe, flight.leg_state,
                              self.sequencer.taking_off)
        return GcsState(
            clearance_m=self._clearance_m, state=state, speed_cap_m_s=speed,
            cap_reason=CapReason[why.upper()],
            map_age_s=None if self._map_t_s is None else max(0.0, now - self._map_t_s))

    def next_deadline(self) -> float:
        return self._next_tick_s

    def stop(self, now: float) -> bytes:
        """Shutdown: hold position, stop streaming, return the last bytes to send."""
        self.sequencer.stop(self.session.state, now)
        return self.session.poll(now)

    def _handle_events(self, now: float) -> None:
        for event in self.session.pop_events():
            if isinstance(event, LinkUp):
                log.info("link up: autopilot %d/%d", event.system_id, event.component_id)
            elif isinstance(event, LinkLost):
                log.warning("link lost (%.1f s silent)", event.silent_s)
            elif isinstance(event, MissionLoaded):
                # Re-checked every few seconds: only a new or changed mission is news.
                log.log(logging.INFO if event.changed else logging.DEBUG,
                        "mission downloaded: %d items%s", len(event.items),
                        " (changed)" if event.changed else " (unchanged)")
                self.sequencer.on_mission(event.items, event.changed, now)
            elif isinstance(event, MissionDownloadFailed):
                log.warning("mission download failed: %s", event.reason)
            elif isinstance(event, ParamValue):
                self._check_param(event)
            elif isinstance(event, ParamRequest):
                self._on_param_request(event, now)
            elif isinstance(event, GuidedTarget):
                # Not while a daemon started in flight waits for GUIDED again (_first_look):
                # it takes over no flight it did not see begin, a GCS's goal included.
                if self._reselect is False:
                    self.sequencer.on_guided_target(event.point, self.session.state, now)
            elif isinstance(event, CommandDone):
                if not event.outcome.ok:
                    log.warning("command failed: %s", event.outcome.describe())
                self.sequencer.on_command_done(event.outcome, now)

    # -- avoidd's own parameters, tuned from the GCS (avoidd.tuning) ----------------------

    def _on_param_request(self, request: ParamRequest, now: float) -> None:
        if request.kind == "list":
            for tunable in TUNABLES:
                self._send_param(tunable)
        elif request.kind == "read":
            if request.index >= 0:
                tunable = TUNABLES[request.index] if request.index < len(TUNABLES) else None
            else:
                tunable = by_name(request.name)
            if tunable is not None:
                self._send_param(tunable)
        else:
            tunable = by_name(request.name)
            if tunable is None:
                if self._tell_once(f"no parameter {request.name}", now):
                    log.warning("PARAM_SET of %r ignored: avoidd has no such parameter (it "
                                "has %s)", request.name, ", ".join(t.name for t in TUNABLES))
                    self.session.statustext(f"no parameter {request.name}", WARNING)
                return
            self._set_param(tunable, request.value, now)

    def _tell_once(self, text: str, now: float) -> bool:
        """False for the same words within _PARAM_REPEAT_S: a GCS resends a set it sees
        answered with another value (MAVProxy three times), and a flood of sets must not
        flood the log and the radio."""
        if text == self._param_told[0] and now - self._param_told[1] < _PARAM_REPEAT_S:
            return False
        self._param_told = (text, now)
        return True

    def _set_param(self, tunable: Tunable, value: float, now: float) -> None:
        """Apply, keep and confirm a GCS's value, or refuse it saying why; the answer is
        the value in force either way (as the parameter protocol asks)."""
        outcome = decide_set(self.config, tunable, value, self.session.state.armed)
        text = outcome.text
        if outcome.config is None:
            if self._tell_once(text, now):
                log.warning("GCS parameter %s", text)
                self.session.statustext(text, WARNING)
        else:
            text += self._apply(outcome.config, tunable)
            unkept = self._keep_value(tunable, outcome.value)
            log.log(logging.WARNING if unkept else logging.INFO, "GCS parameter %s%s",
                    text, unkept)
            self.session.statustext(text + unkept, WARNING if unkept else INFO)
        self._send_param(tunable)

    def _apply(self, config: Config, tunable: Tunable) -> str:
        """Fly on `config` from now on; what is left for later, if anything, as text."""
        self.config = config
        settings = sequencer_settings(config)
        self.sequencer.settings = settings
        self.sequencer.flight.settings = settings
        if tunable.key == "guidance.cruise_speed_m_s":
            # As a DO_CHANGE_SPEED would: the latest word on the speed wins, at once.
            self.sequencer.flight.speed_m_s = config.guidance.cruise_speed_m_s
        if tunable.key == "planning.margin_m":
            if self._rebuild_planner is None:
                return "; planner: at the next start"
            self._rebuild_planner(config)
        return ""

    def _keep_value(self, tunable: Tunable, value: float) -> str:
        """'' when kept (or when nothing keeps values), else why not, as text."""
        if self._keep is None:
            return ""
        try:
            self._keep(tunable.key, value)
        except (OSError, ValueError) as err:
            return f"; not kept: {err}"
        return ""

    def _send_param(self, tunable: Tunable) -> None:
        self.session.param_value(tunable.name, value_of(self.config, tunable),
                                 TUNABLES.index(tunable), len(TUNABLES))

    def _check_param(self, param: ParamValue) -> None:
        """Warn, once per answer, about an autopilot setting that makes a dead daemon unsafe;
        take the autopilot's own fence once all its parameters are known."""
        fence = autopilot_fence(self.session.params)
        if fence is not None and param.name in FENCE_PARAMS:
            self.sequencer.set_autopilot_fence(*fence)
        if param.name == "GUID_TIMEOUT" and param.value > GUID_TIMEOUT_MAX_S + 1e-3:
            log.warning("GUID_TIMEOUT is %.1f s: set it to %.1f (see the README), or a dead "
                        "daemon's last target moves on that long", param.value,
                        GUID_TIMEOUT_MAX_S)
            self.session.statustext(f"GUID_TIMEOUT {param.value:.1f} s: set "
                                    f"{GUID_TIMEOUT_MAX_S:.1f}", WARNING)

    # -- health: every input's age, judged in one place (avoidd.safety.health) -------------

    def on_perception(self, frame_t_s: float | None, frozen_since_s: float | None,
                      map_t_s: float | None) -> None:
        """What perception last reported: its newest frame's arrival, since when frames
        repeat unchanged (None: they do not), and its newest map."""
        self._frame_t_s = frame_t_s
        self._frozen_since_s = frozen_since_s
        self._map_t_s = map_t_s
        self._frame_cadence.seen(frame_t_s)
        self._map_cadence.seen(map_t_s)

    def on_clearance(self, clearance_m: float | None) -> None:
        """Perception's distance to the nearest mapped obstacle (inf: none near)."""
        self._clearance_m = clearance_m

    def on_obstacle_sectors(self, sectors: ObstacleSectors) -> None:
        """The backstop: OBSTACLE_DISTANCE for the autopilot's own proximity avoidance."""
        if self.session.link_up:
            self.session.send(sectors.message())

    def _assess(self, now: float) -> Health:
        state = self.session.state

        def age(t_s: float | None) -> float | None:
            return None if t_s is None or math.isinf(t_s) else now - t_s

        link = state.age("heartbeat", now)
        pose = state.age("position", now)
        inputs = HealthInputs(
            link_age_s=None if math.isinf(link) else link,
            mode_is_guided=state.mode == CopterMode.GUIDED,
            pose_age_s=None if math.isinf(pose) else pose,
            pose_jump_age_s=age(self._pose_jump_t_s),
            camera_age_s=age(self._frame_t_s),
            camera_period_s=self._frame_cadence.typical_s,
            camera_frozen_s=0.0 if self._frozen_since_s is None
            else max(0.0, now - self._frozen_since_s),
            # Before its first map the planner holds by itself ("waiting for the map"), and
            # a take-off needs none: only a map that stops coming is a failure here.
            map_age_s=0.0 if self._map_t_s is None else age(self._map_t_s),
            map_period_s=self._map_cadence.typical_s,
            planner_age_s=age(getattr(self.planning, "last_heard_s", now)),
            planner_alive=getattr(self.planning, "alive", True),
            camera_expected=self._camera_expected,
            planner_expected=self._planner_expected and hasattr(self.planning, "alive"),
            flying_mission=self.sequencer.phase == Phase.ACTIVE,
            awaiting_guided=self.health is not None and self.health.awaiting_guided,
        )
        return assess(inputs, self.health_limits)

    def _act(self, health: Health, now: float) -> None:
        """The health verdict acted on: fly the mission, hold, or send nothing; it also
        restarts a planner that stopped answering and tells the pilot what changed."""
        was = self.health
        self.health = health
        self.session.system_status = health.system_status
        text = self._monitor.update(health)
        if text is not None and self.session.link_up:
            self.session.statustext(text, health.severity)
        if text is not None and self.observer is not None:
            self.observer.on_health(now, health.action.value, health.reasons)
        if health.restart_planner and now >= self._restart_after_s:
            restart = getattr(self.planning, "restart", None)
            if restart is not None:
                log.warning("restarting the planner: %s", ", ".join(health.reasons))
                self._restart_after_s = now + _RESTART_EVERY_S
                restart()
                self.sequencer.planning_lost()
        if not self.session.link_up or self._first_look(now):
            return
        if health.action is Action.OK:
            if was is not None and was.action is not Action.OK:
                self.sequencer.planning_lost()  # what was planned before may be stale
            self.sequencer.tick(self.session.state, now)
        elif health.action is Action.HOLD:
            if self.sequencer.phase in (Phase.HANDED_OVER, Phase.FINISHED):
                # LAND or RTL has the vehicle: only bookkeeping is left (the disarm).
                self.sequencer.tick(self.session.state, now)
            else:
                self.sequencer.safe_hold(self.session.state, now, self.health_limits.hold_kind)

    def _first_look(self, now: float) -> bool:
        """True while a daemon (re)started under a vehicle already flying in GUIDED waits for
        the pilot to select GUIDED again: it never takes over a flight it did not see begin
        (after a crash and a systemd restart, the vehicle holds its last target meanwhile)."""
        state = self.session.state
        if state.heartbeat is None or state.landed_state is None:
            return True  # not yet known whether it flies
        if self._reselect is None:
            self._reselect = (state.armed and not state.landed
                              and state.mode == CopterMode.GUIDED)
            if self._reselect:
                self.session.statustext("started in flight: select GUIDED again to fly on",
                                        WARNING)
        elif self._reselect and state.mode != CopterMode.GUIDED:
            self._reselect = False
        return self._reselect
