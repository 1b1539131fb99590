"""Map the autopilot's time_boot_ms onto our clock, so camera frames can be matched to poses.

MAVLink TIMESYNC: we send tc1 = 0, ts1 = our time in ns; the autopilot answers with
tc1 = its time in ns and our ts1 echoed. Half the round trip is the assumed one-way delay.
We keep the sample with the shortest round trip among recent ones: it bounds the error best.
Until a TIMESYNC reply arrives, message timestamps give a fallback (arrival minus boot time,
the smallest seen), which over-estimates the offset by the link latency.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

_WINDOW = 8
_MAX_RTT_S = 0.5
_RECENT = 3  # round trips that say how slow the link is now


@dataclass(frozen=True)
class SyncSample:
    offset_s: float  # our clock minus autopilot boot clock
    rtt_s: float
    taken_s: float


class TimeSync:
    def __init__(self) -> None:
        self._samples: deque[SyncSample] = deque(maxlen=_WINDOW)
        self._pending: set[int] = set()
        self._fallback: float | None = None
        self._last_boot_ms: int | None = None
        self._recent_rtt: deque[float] = deque(maxlen=_RECENT)

    def request(self, now: float) -> tuple[int, int]:
        """(tc1, ts1) for a TIMESYNC request sent at `now`."""
        ts1 = int(now * 1e9)
        self._pending.add(ts1)
        if len(self._pending) > _WINDOW:
            self._pending.discard(min(self._pending))
        return 0, ts1

    def on_reply(self, tc1: int, ts1: int, now: float) -> bool:
        """Take a TIMESYNC reply; returns False for replies to requests we did not send."""
        if tc1 == 0 or ts1 not in self._pending:
            return False
        self._pending.discard(ts1)
        sent = ts1 / 1e9
        rtt = now - sent
        if rtt < 0:
            return False
        self._recent_rtt.append(rtt)
        if rtt > _MAX_RTT_S:
            return False  # too slow to place a timestamp with, but it says the link is slow
        offset = (sent + now) / 2 - tc1 / 1e9
        self._samples.append(SyncSample(offset, rtt, now))
        return True

    def observe(self, time_boot_ms: int, now: float) -> None:
        """Feed any stamped message, for the fallback estimate. A boot clock that runs
        backwards means the autopilot rebooted: every estimate so far is void."""
        if self._last_boot_ms is not None and time_boot_ms + 1000 < self._last_boot_ms:
            self._samples.clear()
            self._pending.clear()
            self._recent_rtt.clear()
            self._fallback = None
        self._last_boot_ms = time_boot_ms
        candidate = now - time_boot_ms / 1000.0
        if self._fallback is None or candidate < self._fallback:
            self._fallback = candidate

    @property
    def rtt_s(self) -> float | None:
        """How slow the link is now: the longest of the last few round trips (one slow
        reply counts for a few seconds; a link getting slower counts at once)."""
        return max(self._recent_rtt) if self._recent_rtt else None

    @property
    def synced(self) -> bool:
        return bool(self._samples)

    @property
    def offset_s(self) -> float | None:
        """Our clock minus the autopilot's boot clock, in seconds."""
        if self._samples:
            return min(self._samples, key=lambda s: s.rtt_s).offset_s
        return self._fallback

    def to_local(self, time_boot_ms: int) -> float | None:
        """Our-clock time of an autopilot timestamp, or None before any estimate."""
        offset = self.offset_s
        return None if offset is None else time_boot_ms / 1000.0 + offset
