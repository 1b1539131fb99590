"""The failsafe ladder: the ages of every input a flight depends on -> one health verdict.

After PX4-Avoidance's checkFailsafe (the idea only): no module keeps its own timeout and acts on
it; each reports how old its input is, `assess` turns all of them into one `Health`, and the
companion acts on that in exactly one place. `assess` is pure (no clock, no I/O): the caller
measures ages against its own `now`, so every rung of the ladder is a row in a table test.

The ladder, worst rung wins:

- STOP_STREAMING: no autopilot HEARTBEAT for `link_timeout_s`, or the link came back after a
  loss and the vehicle is not in GUIDED. Send nothing to fly with: the autopilot's own
  failsafe, or the pilot, has the vehicle.
- HOLD: pose stale or jumped (avoidd.safety.pose_jump), camera lost or frozen, map or
  planner stale. Brake to a hold and keep streaming
  the hold target. The pose may be the stale input, so the hold must not be a position taken
  from it: a zero-velocity target or BRAKE mode (`HealthLimits.hold_kind`).
- OK: fly.

Slow is not lost: a camera or map stream that keeps time, only slowly (a CPU short of
time), is judged against its own rhythm. Its limit stretches to `STEADY_PERIODS` of its
typical interval lately (`HealthInputs.camera_period_s`, `map_period_s`: the median, which
the gap of a dropout just ended does not stretch), at most `STRETCH_MAX` times the
configured one; the speed cap on old maps (avoidd.mission.map_cap) slows the
vehicle meanwhile, so it flies slower instead of holding on every late frame. A stream that
stops is still lost: its age passes any stretched limit within `STRETCH_MAX` times the
configured one.

Resuming after a link loss is the one thing that needs memory, and it is kept out of `assess`
by passing it through: `Health.awaiting_guided` goes into the next tick's
`HealthInputs.awaiting_guided`. It is set when the link is lost while the vehicle was last seen
in GUIDED, and cleared only by a HEARTBEAT that shows GUIDED over a working link. Until then
the verdict is STOP_STREAMING, so the daemon never takes the vehicle back by itself (not even
start_on_auto's AUTO -> GUIDED switch): someone must select GUIDED. A loss outside GUIDED
interrupted no flight of ours and sets nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.session import STATUSTEXT_PREFIX

__all__ = [
    "Action",
    "Health",
    "HealthInputs",
    "HealthLimits",
    "HealthMonitor",
    "Problem",
    "Reason",
    "assess",
    "steady_limit",
]

LINE_LEN = 50 - len(STATUSTEXT_PREFIX)  # STATUSTEXT.text is char[50], prefix included
# A stream three of its own periods late has missed two arrivals in a row: not slow, lost.
STEADY_PERIODS = 3.0
# However slow the stream was, it is lost once this many times its configured limit old
# (the shipped limits: a camera silent 1.5 s, a map 5 s old).
STRETCH_MAX = 5.0


class Action(Enum):
    """What the companion does this tick, least severe first."""

    OK = "ok"  # fly
    HOLD = "hold"  # brake to a hold, keep streaming the hold target
    STOP_STREAMING = "stop"  # send nothing to fly with


_RANK = {Action.OK: 0, Action.HOLD: 1, Action.STOP_STREAMING: 2}
_VERB = {Action.HOLD: "hold", Action.STOP_STREAMING: "stop"}


class Reason(Enum):
    """Why the verdict is not OK; declared (and reported) most severe first."""

    NO_LINK = "no autopilot heartbeat"
    AWAITING_GUIDED = "link back, not in GUIDED"
    POSE = "pose stale"
    POSE_JUMPED = "pose jumped"
    CAMERA_LOST = "camera lost"
    CAMERA_FROZEN = "camera frozen"
    MAP = "map stale"
    PLANNER_DOWN = "planner down"
    PLANNER_SILENT = "planner silent"

    @property
    def action(self) -> Action:
        stops = (Reason.NO_LINK, Reason.AWAITING_GUIDED)
        return Action.STOP_STREAMING if self in stops else Action.HOLD


_NEVER_TEXT = {
    Reason.NO_LINK: "no autopilot heartbeat yet",
    Reason.POSE: "no pose yet",
    Reason.CAMERA_LOST: "no camera frames yet",
    Reason.MAP: "no map yet",
    Reason.PLANNER_SILENT: "no planner answer yet",
}


@dataclass(frozen=True)
class Problem:
    """One reason with the age that tripped it; `age_s` None = never received (start-up)."""

    reason: Reason
    age_s: float | None = None

    @property
    def never(self) -> bool:
        return self.reason in _NEVER_TEXT and self.age_s is None

    @property
    def text(self) -> str:
        """At most 32 characters, so a STATUSTEXT line fits the verb and a count as well."""
        if self.never:
            return _NEVER_TEXT[self.reason]
        if self.age_s is None:
            return self.reason.value
        return f"{self.reason.value} {_age_text(self.age_s)}"


def _age_text(age_s: float) -> str:
    if not math.isfinite(age_s) or age_s >= 9999:
        return ">9999 s"
    if age_s < 10:
        return f"{age_s:.2f} s"
    return f"{age_s:.1f} s" if age_s < 100 else f"{age_s:.0f} s"


@dataclass(frozen=True, kw_only=True)
class HealthInputs:
    """Everything `assess` looks at, measured by the caller at one `now`.

    Ages are seconds since the input last arrived; None = never arrived. A negative age (clock
    skew) counts as fresh, a NaN one as stale.
    """

    link_age_s: float | None  # newest autopilot HEARTBEAT
    mode_is_guided: bool  # the mode in the newest HEARTBEAT, kept while the link is lost
    pose_age_s: float | None  # newest LOCAL_POSITION_NED
    camera_age_s: float | None  # newest depth frame
    camera_frozen_s: float  # how long frame content has repeated unchanged; 0 = it has not
    map_age_s: float | None  # newest map snapshot handed to the planner
    planner_age_s: float | None  # the planner's last answer or heartbeat
    planner_alive: bool  # False once the planner process has exited
    camera_expected: bool  # False: no camera, or a planner that ignores the map
    planner_expected: bool  # False: no planner process (straight_line plans inline)
    pose_jump_age_s: float | None = None  # since the position estimate last jumped; None: never
    camera_period_s: float | None = None  # typical between frames (Cadence); None: unknown
    map_period_s: float | None = None  # typical between maps (Cadence); None: unknown
    flying_mission: bool = False  # the sequencer is streaming a mission (ACTIVE vs STANDBY)
    awaiting_guided: bool = False  # the previous Health.awaiting_guided


@dataclass(frozen=True)
class HealthLimits:
    """How old each input may get before it counts as lost; exactly at the limit is fine."""

    camera_timeout_s: float
    camera_frozen_s: float  # 0 = never call the camera frozen
    pose_timeout_s: float
    map_timeout_s: float
    planner_timeout_s: float
    link_timeout_s: float
    pose_settle_s: float  # hold this long after a pose jump, while the map rebuilds
    hold_kind: str  # position: zero-velocity target in GUIDED; brake: BRAKE mode


@dataclass(frozen=True)
class Health:
    """The verdict: what to do, why (most severe first), and how to show it."""

    action: Action
    problems: tuple[Problem, ...]
    restart_planner: bool
    system_status: int  # MAV_STATE_* for our HEARTBEAT
    awaiting_guided: bool  # feed into the next HealthInputs.awaiting_guided

    @property
    def ok(self) -> bool:
        return self.action is Action.OK

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(p.text for p in self.problems)

    @property
    def statustext(self) -> str:
        """One line of at most LINE_LEN characters: the verb and as many reasons as fit."""
        if not self.problems:
            return "healthy"
        texts = self.reasons
        verb = _VERB[self.action]
        line = ""
        for shown in range(len(texts), 0, -1):
            more = len(texts) - shown
            line = f"{verb}: {', '.join(texts[:shown])}" + (f" +{more}" if more else "")
            if len(line) <= LINE_LEN:
                return line
        return line[:LINE_LEN]

    @property
    def severity(self) -> int:
        """MAV_SEVERITY_* to send `statustext` with."""
        return {Action.OK: mavlink.MAV_SEVERITY_INFO,
                Action.HOLD: mavlink.MAV_SEVERITY_WARNING,
                Action.STOP_STREAMING: mavlink.MAV_SEVERITY_CRITICAL}[self.action]


def _stale(age_s: float | None, limit_s: float) -> bool:
    """None (never) and NaN are stale; `not <=` makes NaN fail closed."""
    return age_s is None or not age_s <= limit_s


def steady_limit(limit_s: float, period_s: float | None) -> float:
    """`limit_s` stretched for a stream that keeps time slowly (see the module docstring);
    an unknown or NaN period stretches nothing."""
    if period_s is None or not period_s > 0:
        return limit_s
    return min(max(limit_s, STEADY_PERIODS * period_s), STRETCH_MAX * limit_s)


def assess(inputs: HealthInputs, limits: HealthLimits) -> Health:
    """The verdict for one tick. Pure: the same inputs always give the same Health.

    The checks run in `Reason` order, so the problems come out most severe first.
    """
    found: list[Problem] = []
    restart_planner = False

    link_up = not _stale(inputs.link_age_s, limits.link_timeout_s)
    if link_up:
        awaiting = inputs.awaiting_guided and not inputs.mode_is_guided
        if awaiting:
            found.append(Problem(Reason.AWAITING_GUIDED))
    else:
        found.append(Problem(Reason.NO_LINK, inputs.link_age_s))
        was_up = inputs.link_age_s is not None
        awaiting = inputs.awaiting_guided or (was_up and inputs.mode_is_guided)

    if _stale(inputs.pose_age_s, limits.pose_timeout_s):
        found.append(Problem(Reason.POSE, inputs.pose_age_s))
    jump = inputs.pose_jump_age_s
    if jump is not None and not jump >= limits.pose_settle_s:
        found.append(Problem(Reason.POSE_JUMPED, jump))
    if inputs.camera_expected:
        if _stale(inputs.camera_age_s,
                  steady_limit(limits.camera_timeout_s, inputs.camera_period_s)):
            found.append(Problem(Reason.CAMERA_LOST, inputs.camera_age_s))
        if (inputs.camera_age_s is not None and limits.camera_frozen_s > 0
                and not inputs.camera_frozen_s <= limits.camera_frozen_s):
            found.append(Problem(Reason.CAMERA_FROZEN, inputs.camera_frozen_s))
        if _stale(inputs.map_age_s, steady_limit(limits.map_timeout_s, inputs.map_period_s)):
            found.append(Problem(Reason.MAP, inputs.map_age_s))
    if inputs.planner_expected:
        if not inputs.planner_alive:
            found.append(Problem(Reason.PLANNER_DOWN))
            restart_planner = True
        elif _stale(inputs.planner_age_s, limits.planner_timeout_s):
            found.append(Problem(Reason.PLANNER_SILENT, inputs.planner_age_s))
            # Not answered yet is a planner still starting (OMPL loads slowly): let it.
            restart_planner = inputs.planner_age_s is not None

    action = max((p.reason.action for p in found), key=_RANK.__getitem__, default=Action.OK)
    status = _system_status(action, found, inputs)
    return Health(action, tuple(found), restart_planner, status, awaiting)


def _system_status(action: Action, found: list[Problem], inputs: HealthInputs) -> int:
    """ACTIVE when flying a mission, STANDBY when healthy but idle or idle on purpose (waiting
    for GUIDED), BOOT while inputs are still arriving for the first time, else CRITICAL."""
    if action is Action.OK:
        return mavlink.MAV_STATE_ACTIVE if inputs.flying_mission else mavlink.MAV_STATE_STANDBY
    rest = [p for p in found if p.reason is not Reason.AWAITING_GUIDED]
    if not rest:
        return mavlink.MAV_STATE_STANDBY
    if all(p.never for p in rest) and not inputs.flying_mission:
        return mavlink.MAV_STATE_BOOT
    return mavlink.MAV_STATE_CRITICAL


class HealthMonitor:
    """Turns a stream of Health into STATUSTEXT lines: one per change of the set of reasons
    (ages changing every tick are not news), and "healthy again" on recovery."""

    def __init__(self) -> None:
        self._reasons: frozenset[Reason] | None = None

    def update(self, health: Health) -> str | None:
        reasons = frozenset(p.reason for p in health.problems)
        if reasons == self._reasons:
            return None
        first = self._reasons is None
        self._reasons = reasons
        if not reasons:
            return None if first else "healthy again"
        return health.statustext
