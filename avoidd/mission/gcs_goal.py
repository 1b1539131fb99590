"""Goals set from the GCS map ("Fly To Here", "Go to location", MAVProxy's `guided`), as a
companion on the autopilot's own serial port can learn them.

What ArduPilot Copter does with them: a MISSION_ITEM(_INT) with current=2, a COMMAND_INT
MAV_CMD_DO_REPOSITION and a SET_POSITION_TARGET_GLOBAL_INT all end, in GUIDED, as a position
target (ModeGuided::set_destination) that it flies to in a straight line; it reports that
target in POSITION_TARGET_GLOBAL_INT while its GUIDED mode holds a position target
(ModeGuided::get_wp), and reports nothing for a position + velocity target, which is what
avoidd's legs send. None of the GCS's own messages reach a companion without a router, but
that report does: a reported target avoidd did not set is a goal from the GCS.

Sans-I/O: reports, setpoints sent and `now` in, a goal (or nothing) out.
"""

from __future__ import annotations

import math
from collections import deque

from avoidd.geometry import NED
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mission.ports import INFO, AutopilotPort
from avoidd.mission.steps import Bounds

SAME_M = 1.0  # a report this close to a target we set is ours (float32 altitude, 1e-7 deg)
OWN_MEMORY_S = 3.0  # reports lag the setpoint they show by a stream period and the link
NEAR_M = 2.0  # ArduPilot's own holds (after a take-off, at a stopping point) are this near
MIN_ABOVE_HOME_M = 0.5


class GoalWatch:
    """Tells a guided target the GCS set from one avoidd or ArduPilot itself set."""

    def __init__(self, max_accel_m_s2: float) -> None:
        self._accel = max(max_accel_m_s2, 0.1)
        self._own: deque[tuple[float, NED]] = deque()
        # The last position alone sent, however long ago, while no other target followed:
        # the autopilot reports it for as long as it holds it.
        self._held: NED | None = None
        self._last: NED | None = None  # the last goal taken: reported again, it is not new

    def sent(self, sp: Setpoint, now: float) -> None:
        """A setpoint avoidd sent: a position alone is one ArduPilot will report."""
        if sp.position_ned is not None and sp.velocity_ned is None:
            self._own.append((now, sp.position_ned))
            self._held = sp.position_ned
        else:
            self._held = None

    def reported(self, target: NED, here: NED, velocity: NED, now: float) -> NED | None:
        """The target the autopilot reports, the vehicle's position and velocity: the
        target when it is a new goal from the GCS, else None."""
        while self._own and now - self._own[0][0] > OWN_MEMORY_S:
            self._own.popleft()
        if any(math.dist(target, own) <= SAME_M for _, own in self._own) or \
                (self._held is not None and math.dist(target, self._held) <= SAME_M):
            return None
        if self._last is not None and math.dist(target, self._last) <= SAME_M:
            return None
        speed = math.hypot(*velocity)
        if math.dist(target, here) <= NEAR_M + speed * speed / (2.0 * self._accel):
            return None
        self._last = target
        return target

    def forget(self) -> None:
        """The vehicle landed or disarmed: the same goal sent again is a new one."""
        self._last = self._held = None
        self._own.clear()


def check_goal(goal: NED, here: NED, bounds: Bounds) -> str | None:
    """Why `goal` cannot be flown from `here` inside `bounds` (one line), or None."""
    if not all(math.isfinite(v) for v in goal):
        return "position not finite"
    above_home = bounds.home[2] - goal[2]
    if above_home < MIN_ABOVE_HOME_M:
        return f"altitude {above_home:.1f} m is below {MIN_ABOVE_HOME_M:g} m above home"
    if above_home > bounds.ceiling_m + 1e-6:
        return (f"altitude {above_home:.0f} m is above the {bounds.ceiling_m:g} m ceiling "
                "(planning.max_altitude_m)")
    leg = math.hypot(goal[0] - here[0], goal[1] - here[1])
    if leg > bounds.max_leg_m:
        return f"{leg:.0f} m away, over mission.max_leg_m {bounds.max_leg_m:g} m"
    off = math.hypot(goal[0] - bounds.home[0], goal[1] - bounds.home[1])
    if bounds.radius_m is not None and off > bounds.radius_m:
        return f"{off:.0f} m from home, outside the {bounds.radius_m:g} m fence"
    return None


class WatchedPort:
    """The autopilot port, with every setpoint sent also told to the GoalWatch."""

    def __init__(self, port: AutopilotPort, watch: GoalWatch) -> None:
        self._port = port
        self._watch = watch

    def set_mode(self, mode: int, now: float) -> None:
        self._port.set_mode(mode, now)

    def command(self, command: int, params: tuple[float, ...], now: float) -> None:
        self._port.command(command, params, now)

    def statustext(self, text: str, severity: int = INFO) -> None:
        self._port.statustext(text, severity)

    def send_setpoint(self, sp: Setpoint, now: float) -> None:
        self._watch.sent(sp, now)
        self._port.send_setpoint(sp, now)
