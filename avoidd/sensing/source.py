"""The one interface every depth source offers the perception worker, and its shared parts.

Sources block (they run in the perception worker, never in the MAVLink loop) and survive their
device: a failure is counted, the device is reopened with backoff, and `read` returns None
rather than raising. Only a configuration error found at `open` raises (FrameError), because
no retry can fix it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from avoidd.sensing.frame import DepthFrame

__all__ = ["Backoff", "DepthSource", "ReconnectingSource", "SourceStats", "SourceUnavailable"]

log = logging.getLogger(__name__)

Clock = Callable[[], float]
Sleep = Callable[[float], None]


@dataclass
class SourceStats:
    """Counters a source keeps, for health reporting; they only grow."""

    frames: int = 0  # frames returned by read()
    dropped: int = 0  # frames seen but not returned (undecodable, or missing from a sequence)
    errors: int = 0  # failed opens, reads, decodes and protocol errors
    reconnects: int = 0  # successful reopen after a failure
    unsynced: int = 0  # frames stamped with arrival time for lack of a clock mapping
    resyncs: int = 0  # times a byte stream was out of step and realigned on the next header


class DepthSource(Protocol):
    stats: SourceStats

    def open(self) -> None:
        """Start the source; raises FrameError only for a configuration error."""

    def read(self, timeout_s: float) -> DepthFrame | None:
        """The next frame, or None if none came within about `timeout_s`; never raises."""

    def close(self) -> None:
        """Release the device; idempotent."""


class Backoff:
    """When the next reconnection may be tried: `first_s`, doubling up to `max_s`.

    A camera that is unplugged is retried quickly at first and then every `max_s`, so a
    replug is picked up within `max_s` without spinning on a missing device.
    """

    def __init__(self, first_s: float = 0.1, max_s: float = 2.0) -> None:
        if not 0 < first_s <= max_s:
            raise ValueError(f"need 0 < first_s <= max_s, got {first_s}, {max_s}")
        self.first_s = first_s
        self.max_s = max_s
        self._delay_s = first_s
        self._next_s = float("-inf")

    def failed(self, now: float) -> None:
        self._next_s = now + self._delay_s
        self._delay_s = min(self._delay_s * 2.0, self.max_s)

    def succeeded(self) -> None:
        self._delay_s = self.first_s
        self._next_s = float("-inf")

    def wait_s(self, now: float) -> float:
        """Seconds until the next attempt is allowed (0 if it is now)."""
        return max(0.0, self._next_s - now)


class SourceUnavailable(Exception):
    """Raised by a source's `_connect` when the device or server is not there (yet)."""


class ReconnectingSource:
    """`read` written once: connect with backoff, read, and on loss disconnect and retry.

    Subclasses implement `_connect` (raise SourceUnavailable), `_disconnect`, `_connected`
    and `_read_frame(deadline)`, which returns a frame or None and calls `_lost` when the
    device is gone. Like python-can's BusABC, the public loop lives in one place.
    """

    name = "depth source"

    def __init__(self, *, clock: Clock = time.monotonic, sleep: Sleep = time.sleep,
                 backoff: Backoff | None = None) -> None:
        self.stats = SourceStats()
        self._clock = clock
        self._sleep = sleep
        self._backoff = backoff or Backoff()
        self._ever_connected = False
        self._failing = False  # warn once per outage, then only at debug level

    def read(self, timeout_s: float) -> DepthFrame | None:
        deadline = self._clock() + timeout_s
        while True:
            now = self._clock()
            if not self._connected():
                wait = self._backoff.wait_s(now)
                if wait > 0:
                    if now + wait > deadline:
                        self._sleep(max(0.0, deadline - now))
                        return None
                    self._sleep(wait)
                self._try_connect()
                continue
            try:
                frame = self._read_frame(deadline)
            except Exception:  # a bug or an odd device must not take perception down
                log.exception("%s: unexpected error while reading", self.name)
                self._lost("unexpected error")
                continue
            if frame is not None:
                self.stats.frames += 1
                # Reset only on a frame: a device that opens but never streams keeps backing off.
                self._backoff.succeeded()
                self._failing = False
                return frame
            if self._clock() >= deadline:
                return None

    def close(self) -> None:
        self._disconnect()

    def _try_connect(self) -> None:
        """One connection attempt; a failure is counted and backs off."""
        try:
            self._connect()
        except SourceUnavailable as err:
            self._unavailable(err)
            return
        except Exception as err:
            log.exception("%s: unexpected error while connecting", self.name)
            self._unavailable(SourceUnavailable(f"unexpected error: {err}"))
            return
        if self._ever_connected:
            self.stats.reconnects += 1
            log.info("%s: reconnected", self.name)
        self._ever_connected = True

    def _unavailable(self, err: SourceUnavailable) -> None:
        self.stats.errors += 1
        self._backoff.failed(self._clock())
        self._log_failure(str(err))

    def _lost(self, reason: str) -> None:
        """The device went away mid-stream: count it, drop it, and retry after a backoff."""
        self.stats.errors += 1
        self._disconnect()
        self._backoff.failed(self._clock())
        self._log_failure(f"{reason}; reconnecting")

    def _log_failure(self, message: str) -> None:
        log.log(logging.DEBUG if self._failing else logging.WARNING, "%s: %s", self.name, message)
        self._failing = True

    def _connect(self) -> None:
        raise NotImplementedError

    def _disconnect(self) -> None:
        raise NotImplementedError

    def _connected(self) -> bool:
        raise NotImplementedError

    def _read_frame(self, deadline: float) -> DepthFrame | None:
        raise NotImplementedError
