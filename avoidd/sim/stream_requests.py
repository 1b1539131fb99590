"""Sans-I/O: ask an autopilot for the pose streams the external camera renders from.

ArduPilot Copter streams nothing but HEARTBEAT and STATUSTEXT on a port whose SRn_ rates are
0 (the default), so the camera must ask. It asks with MAV_CMD_SET_MESSAGE_INTERVAL for
LOCAL_POSITION_NED and ATTITUDE, and falls back to REQUEST_DATA_STREAM (ArduPilot's
MAV_DATA_STREAM_POSITION holds LOCAL_POSITION_NED, EXTRA1 holds ATTITUDE; it sends no ACK for
it) when the command is refused, or when the streams have not come within `fallback_after_s`.
A stream flows when it arrives at half the rate asked or more (a port set to a few Hz is too
slow to follow a flight). While the autopilot is heard but a stream stops or slows (a reboot
forgets the intervals, another ground station turned them down) it asks again; after a link
loss (nothing heard for `lost_after_s`) it waits for the autopilot, then asks again. Time is
passed in.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

POSE_KINDS = ("LOCAL_POSITION_NED", "ATTITUDE")
_MSG_IDS = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE)
_DATA_STREAMS = (mavlink.MAV_DATA_STREAM_POSITION, mavlink.MAV_DATA_STREAM_EXTRA1)
INTERVAL, DATA_STREAM = "SET_MESSAGE_INTERVAL", "REQUEST_DATA_STREAM"
HEARTBEAT_EVERY_S = 1.0  # so a udpout or TCP peer knows the camera is there
RETRY_EVERY_S = 1.0  # an unanswered request is sent again this often (UDP loses packets)
RATE_WINDOW_S = 1.0  # a stream's rate is what arrived in this long


def camera_heartbeat(mav: Any) -> MAVLinkMessage:
    return mav.heartbeat_encode(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                mavlink.MAV_STATE_ACTIVE)


class StreamRequests:
    """What to send next so that both pose streams flow from `target`, and why."""

    def __init__(self, rate_hz: float, *, fallback_after_s: float = 3.0,
                 silent_after_s: float = 2.0, lost_after_s: float = 3.0) -> None:
        if not rate_hz > 0:
            raise ValueError(f"stream rate: must be > 0 Hz, got {rate_hz}")
        self.rate_hz = rate_hz
        self.fallback_after_s = fallback_after_s
        self.silent_after_s = silent_after_s
        self.lost_after_s = lost_after_s
        self.method = INTERVAL  # the one being tried, or the one that worked
        self.flowing = False
        self.requests_sent = 0
        self.notes: list[str] = []  # what changed and why, for the caller to log
        self._heard_s: float | None = None  # anything from the autopilot
        self._arrivals: dict[str, deque[float]] = {k: deque() for k in POSE_KINDS}
        self._asking_since_s: float | None = None
        self._sent_s = -float("inf")
        self._heartbeat_s = -float("inf")
        self._lost = False
        self._refused = False

    def observe(self, msg: MAVLinkMessage, now: float, own_component: int) -> None:
        """A message from the autopilot being followed (the caller filters the source)."""
        self._heard_s = now
        kind = msg.get_type()
        if kind in POSE_KINDS:
            self._arrivals[kind].append(now)
        elif (kind == "COMMAND_ACK" and self.method == INTERVAL
              and msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
              and getattr(msg, "target_component", 0) in (0, own_component)
              and msg.result not in (mavlink.MAV_RESULT_ACCEPTED,
                                     mavlink.MAV_RESULT_IN_PROGRESS)):
            self._refused = True

    def due(self, now: float, target: tuple[int, int] | None,
            mav: Any) -> list[MAVLinkMessage]:
        """The messages to send now (built with `mav`, a pymavlink MAVLink encoder)."""
        out = []
        if now - self._heartbeat_s >= HEARTBEAT_EVERY_S:
            self._heartbeat_s = now
            out.append(camera_heartbeat(mav))
        if target is None or self._heard_s is None:
            return out
        self._update(now)
        if self._asking_since_s is not None and now - self._sent_s >= RETRY_EVERY_S:
            self._sent_s = now
            self.requests_sent += 1
            out.extend(self._requests(target, mav))
        return out

    def _update(self, now: float) -> None:
        assert self._heard_s is not None
        if now - self._heard_s > self.lost_after_s:
            if not self._lost:
                self._lost = True
                self.flowing, self._asking_since_s = False, None
                self.notes.append(f"autopilot silent for {self.lost_after_s:g} s: link lost, "
                                  "will ask for its streams again when it is back")
            return
        if self._lost:
            self._lost = False
            self.notes.append("autopilot heard again")
        both = all(self._arrives(k, now) for k in POSE_KINDS)
        if self.flowing and not both:
            self.flowing = False
            self.notes.append(f"pose streams stopped or below {self.rate_hz / 2:g} Hz: "
                              "asking again")
        if both and not self.flowing:
            self.flowing, self._asking_since_s = True, None
            self.notes.append(f"pose streams flowing ({self.method})")
        if self.flowing:
            return
        if self._asking_since_s is None:
            self._start(now)
        elif self._refused or now - self._asking_since_s > self.fallback_after_s:
            why = ("refused" if self._refused else
                   f"no streams after {self.fallback_after_s:g} s")
            self.method = DATA_STREAM if self.method == INTERVAL else INTERVAL
            self.notes.append(f"{why}: trying {self.method}")
            self._start(now)

    def _arrives(self, kind: str, now: float) -> bool:
        """Whether `kind` came in the last silent_after_s, at half the rate asked or more."""
        times = self._arrivals[kind]
        while times and now - times[0] > max(RATE_WINDOW_S, self.silent_after_s):
            times.popleft()
        if not times or now - times[-1] > self.silent_after_s:
            return False
        recent = sum(1 for t in times if now - t <= RATE_WINDOW_S)
        return recent >= max(1.0, self.rate_hz * RATE_WINDOW_S / 2)

    def _start(self, now: float) -> None:
        self._asking_since_s = now
        self._sent_s = -float("inf")
        self._refused = False

    def _requests(self, target: tuple[int, int], mav: Any) -> list[MAVLinkMessage]:
        system, component = target
        if self.method == INTERVAL:
            return [mav.command_long_encode(system, component,
                                            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                            1e6 / self.rate_hz, 0, 0, 0, 0, 0)
                    for msg_id in _MSG_IDS]
        rate = max(1, min(65535, round(self.rate_hz)))  # whole Hz (uint16)
        return [mav.request_data_stream_encode(system, component, stream, rate, 1)
                for stream in _DATA_STREAMS]
