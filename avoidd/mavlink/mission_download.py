"""Download the autopilot's mission with the MAVLink mission protocol, sans I/O.

MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT (per item, retried on timeout)
-> MISSION_ITEM_INT ... -> MISSION_ACK. Items arriving out of order or duplicated are tolerated;
the transfer fails, naming the step, once a request has gone unanswered `retries` times.
"""

from __future__ import annotations

from enum import Enum

from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.mission_items import MissionItem

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


class DownloadState(Enum):
    WAITING_COUNT = "waiting_count"
    RECEIVING = "receiving"
    DONE = "done"
    FAILED = "failed"


class MissionDownload:
    """One download transaction. Build it, then pump `on_message` and `poll`."""

    def __init__(self, mav: mavlink.MAVLink, target_system: int, target_component: int,
                 now: float, timeout_s: float, retries: int) -> None:
        self._mav = mav
        self._target = (target_system, target_component)
        self._timeout_s = timeout_s
        self._retries = retries
        self.state = DownloadState.WAITING_COUNT
        self.error: str | None = None
        self.count = 0
        self.items: dict[int, MissionItem] = {}
        self._next_seq = 0
        self._deadline = now  # send the first request on the first poll
        self._attempts = 0
        self.requests_sent = 0

    @property
    def finished(self) -> bool:
        return self.state in (DownloadState.DONE, DownloadState.FAILED)

    def result(self) -> list[MissionItem]:
        if self.state != DownloadState.DONE:
            raise RuntimeError(f"mission download not done: {self.state.value}")
        return [self.items[i] for i in range(self.count)]

    def on_message(self, msg: MAVLinkMessage, now: float) -> list[MAVLinkMessage]:
        """Feed an autopilot message; returns messages to send at once."""
        if self.finished or getattr(msg, "mission_type", MISSION) != MISSION:
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT" and self.state == DownloadState.WAITING_COUNT:
            self.count = msg.count
            if self.count == 0:
                return self._finish(now)
            self.state = DownloadState.RECEIVING
            return self._request(0, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.state == DownloadState.RECEIVING:
            if msg.seq != self._next_seq:
                return []
            self.items[msg.seq] = MissionItem.from_msg(msg)
            if msg.seq + 1 >= self.count:
                return self._finish(now)
            return self._request(msg.seq + 1, now)
        if kind == "MISSION_ACK" and msg.type != mavlink.MAV_MISSION_ACCEPTED:
            entry = mavlink.enums["MAV_MISSION_RESULT"].get(msg.type)
            self._fail(f"autopilot refused the download: {entry.name if entry else msg.type}")
        return []

    def poll(self, now: float) -> list[MAVLinkMessage]:
        """Resend the outstanding request on timeout; fail after the retries run out."""
        if self.finished or now < self._deadline:
            return []
        if self._attempts > self._retries:
            step = ("MISSION_COUNT" if self.state == DownloadState.WAITING_COUNT
                    else f"item {self._next_seq} of {self.count}")
            self._fail(f"no answer for {step} after {self._attempts} requests")
            return []
        if self.state == DownloadState.WAITING_COUNT:
            return self._send(self._mav.mission_request_list_encode(*self._target, MISSION), now)
        return self._send(
            self._mav.mission_request_int_encode(*self._target, self._next_seq, MISSION), now)

    def _request(self, seq: int, now: float) -> list[MAVLinkMessage]:
        self._next_seq = seq
        self._attempts = 0
        return self._send(self._mav.mission_request_int_encode(*self._target, seq, MISSION), now)

    def _send(self, msg: MAVLinkMessage, now: float) -> list[MAVLinkMessage]:
        self._attempts += 1
        self.requests_sent += 1
        self._deadline = now + self._timeout_s
        return [msg]

    def _finish(self, now: float) -> list[MAVLinkMessage]:
        self.state = DownloadState.DONE
        return [self._mav.mission_ack_encode(*self._target, mavlink.MAV_MISSION_ACCEPTED, MISSION)]

    def _fail(self, why: str) -> None:
        self.state = DownloadState.FAILED
        self.error = why
