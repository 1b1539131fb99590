"""Per-link message intervals: ArduPilot-like default rates, MAV_CMD_SET_MESSAGE_INTERVAL.

ArduPilot keeps stream rates per link, so a companion asking for 50 Hz attitude does not
flood the radio link to the GCS; so does this schedule, one instance per channel.
"""

from __future__ import annotations

from avoidd.mavlink.codec import mavlink

m = mavlink
DEFAULT_INTERVALS_S: dict[int, float] = {
    m.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    m.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    m.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    m.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    m.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    m.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    m.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    m.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 5.0,
}
MIN_INTERVAL_S = 0.02  # 50 Hz: the fastest any stream is sent
# An ArduPilot whose stream rates are all 0 sends only its heartbeat unasked.
ON_REQUEST_INTERVALS_S: dict[int, float] = {m.MAVLINK_MSG_ID_HEARTBEAT: 1.0}


class StreamSchedule:
    """When each streamed message is next due on one link."""

    def __init__(self, now: float, streamable: set[int],
                 defaults: dict[int, float] = DEFAULT_INTERVALS_S) -> None:
        self._streamable = streamable
        self._defaults = defaults  # what is sent unasked, and interval 0 restores
        self._interval_s: dict[int, float] = dict(defaults)
        self._next_s: dict[int, float] = {msg_id: now for msg_id in self._interval_s}

    def set_interval(self, msg_id: int, interval_us: float, now: float) -> bool:
        """MAVLink: MAV_CMD_SET_MESSAGE_INTERVAL param2: -1 disable, 0 default, else us."""
        if msg_id not in self._streamable:
            return False
        if interval_us < 0:
            self._interval_s.pop(msg_id, None)
            self._next_s.pop(msg_id, None)
            return True
        if interval_us == 0:
            if msg_id not in self._defaults:
                self._interval_s.pop(msg_id, None)
                self._next_s.pop(msg_id, None)
                return True
            interval_s = self._defaults[msg_id]
        else:
            interval_s = max(interval_us * 1e-6, MIN_INTERVAL_S)
        self._interval_s[msg_id] = interval_s
        self._next_s[msg_id] = now
        return True

    def interval_us(self, msg_id: int) -> int:
        """MAVLink: MESSAGE_INTERVAL.interval_us (-1 disabled, 0 not available)."""
        if msg_id not in self._streamable:
            return 0
        interval = self._interval_s.get(msg_id)
        return -1 if interval is None else int(round(interval * 1e6))

    def due(self, now: float) -> list[int]:
        """Messages due at `now`; each is then rescheduled one interval later."""
        out = []
        for msg_id, next_s in self._next_s.items():
            if now + 1e-9 >= next_s:
                out.append(msg_id)
                interval = self._interval_s[msg_id]
                following = next_s + interval
                # After a stall, resume the rhythm instead of sending a burst.
                self._next_s[msg_id] = following if following > now else now + interval
        return out
