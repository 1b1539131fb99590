"""Sans-I/O: ArduPilot SITL's true state, as a ground station's link carries it, turned into
the track the project's judges read (avoidd.sim.track.TrackSample), with avoidd's
STATUSTEXTs on the side.

The truth is SIM_STATE, the state of SITL's physics (not the EKF's estimate the daemon and
the camera see), asked for with SET_MESSAGE_INTERVAL because Copter streams nothing unasked.
SIM_STATE carries no time, so each sample is put on the autopilot's clock (time_boot_ms, the
clock the external camera renders moving obstacles on) through the smallest offset between
arrival and boot time seen in the messages that carry time_boot_ms: the one least delayed.
Arrival times are passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.geo import GeoPoint, geo_to_ned
from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.sim.track import TrackSample

TRUTH_HZ = 50.0
STATE_HZ = 10.0  # EXTENDED_SYS_STATE (landed or not) and SYSTEM_TIME (the clock)
ASK_EVERY_S = 2.0  # requests are sent again this often while a stream is missing or slow
RATE_WINDOW_S = 1.0
AVOIDD_COMPONENT = mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE
_STREAMS = ((mavlink.MAVLINK_MSG_ID_SIM_STATE, TRUTH_HZ),
            (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, STATE_HZ),
            (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, STATE_HZ),
            (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, STATE_HZ))


@dataclass(frozen=True)
class Text:
    at_s: float  # arrival, on the caller's clock
    text: str


class SitlTruth:
    """The true track of the autopilot `target` (system, component), NED about `home`."""

    def __init__(self, home: GeoPoint, target: tuple[int, int] = (1, 1)) -> None:
        self.home = home
        self.target = target
        self.track: list[TrackSample] = []
        # The EKF's LOCAL_POSITION_NED (what the daemon and the camera see), with the true
        # position then: (boot s, estimate NED, truth NED).
        self.estimates: list[tuple[float, tuple[float, float, float],
                                   tuple[float, float, float]]] = []
        self.texts: list[Text] = []  # avoidd's, in arrival order
        self.mode: int | None = None
        self.armed = False
        self.landed_state: int | None = None
        self._offset_s: float | None = None  # arrival minus boot time, smallest seen
        self._arrivals: list[float] = []
        self._asked_s = -math.inf

    def observe(self, msg: MAVLinkMessage, now_s: float) -> None:
        """One message as it arrived at `now_s`."""
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        if kind == "STATUSTEXT" and source[1] == AVOIDD_COMPONENT:
            self.texts.append(Text(now_s, msg.text))
            return
        if source != self.target:
            return
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            offset = now_s - boot_ms / 1000.0
            if self._offset_s is None or offset < self._offset_s:
                self._offset_s = offset
        if kind == "HEARTBEAT":
            self.mode = msg.custom_mode
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "SIM_STATE" and self._offset_s is not None and self.mode is not None:
            self._sim_state(msg, now_s)
        elif kind == "LOCAL_POSITION_NED" and self.track:
            s = self.track[-1]
            self.estimates.append((msg.time_boot_ms / 1000.0, (msg.x, msg.y, msg.z),
                                   (s.north_m, s.east_m, s.down_m)))

    def _sim_state(self, msg: MAVLinkMessage, now_s: float) -> None:
        lat, lon = _degrees(msg.lat_int, msg.lat), _degrees(msg.lon_int, msg.lon)
        north, east, down = geo_to_ned(self.home, GeoPoint(lat, lon, msg.alt))
        landed = (self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
                  if self.landed_state is not None else not self.armed)
        t_s = self.boot_s(now_s)
        if self.track and t_s <= self.track[-1].t_s:
            return
        self.track.append(TrackSample(
            t_s=t_s, north_m=north, east_m=east, down_m=down, vn_m_s=msg.vn, ve_m_s=msg.ve,
            vd_m_s=msg.vd, yaw_rad=msg.yaw, mode=int(self.mode or 0), armed=self.armed,
            landed=landed))
        self._arrivals.append(now_s)
        while self._arrivals[0] < now_s - RATE_WINDOW_S:
            self._arrivals.pop(0)

    def boot_s(self, now_s: float) -> float:
        """`now_s` on the autopilot's clock (its seconds since boot)."""
        if self._offset_s is None:
            raise ValueError("the autopilot's clock is not known yet")
        return now_s - self._offset_s

    def flowing(self, now_s: float) -> bool:
        """SIM_STATE arrives at half the rate asked or more."""
        recent = [t for t in self._arrivals if t >= now_s - RATE_WINDOW_S]
        return len(recent) >= 0.5 * TRUTH_HZ * RATE_WINDOW_S

    def due_requests(self, now_s: float, mav) -> list[MAVLinkMessage]:
        """SET_MESSAGE_INTERVAL for every stream the track needs, while the truth is not
        flowing (another ground station's stream request may reset the intervals)."""
        if self.flowing(now_s) or now_s - self._asked_s < ASK_EVERY_S:
            return []
        self._asked_s = now_s
        system, component = self.target
        return [mav.command_long_encode(system, component, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                        0, msg_id, 1e6 / hz, 0, 0, 0, 0, 0)
                for msg_id, hz in _STREAMS]

    def said(self, text: str) -> bool:
        return any(text in t.text for t in self.texts)


def _degrees(e7: int, value: float) -> float:
    """SIM_STATE's position in degrees: the int field when set (ArduPilot fills the float one
    with degrees * 1e7, against the message's definition)."""
    if e7:
        return e7 / 1e7
    return value / 1e7 if abs(value) > 360.0 else value
