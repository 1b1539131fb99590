"""events.jsonl: what planning and the health check did in a recorded flight, one JSON
object a line, for the report. The tlog holds every message, but not the replans, their
latencies, the brakes, the planning failures or the whole list of reasons for a hold (the
STATUSTEXT is cut at 50 characters): the daemon adds those here, nothing else.

`EventsFile` is the daemon's FlightObserver while it records: each event is queued and a
thread writes it (the MAVLink loop never waits for a disk), so nothing grows in memory.
`read_events` reads the lines back; a half-written last line, as a crash leaves, is skipped.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from avoidd.geometry import NED
from avoidd.planning.replanner import PlanFailed

__all__ = ["EVENTS", "EventsFile", "health_event", "read_events"]

log = logging.getLogger(__name__)

EVENTS = "events.jsonl"


def health_event(now: float, action: str, reasons: tuple[str, ...]) -> dict[str, Any]:
    return {"t_s": now, "kind": "health", "action": action, "reasons": list(reasons)}


class EventsFile:
    """A FlightObserver that appends each event to `folder`/events.jsonl. `clock` stamps
    the one event reported without a time (a replanned path's first setpoint)."""

    def __init__(self, folder: str | Path, clock: Callable[[], float],
                 queue_limit: int = 1024) -> None:
        self.path = Path(folder) / EVENTS
        self.clock = clock
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - its life long
        self._queue: queue.Queue[dict[str, Any] | None] = queue.Queue(queue_limit)
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="avoidd-events", daemon=True)
        self._thread.start()

    def on_path(self, now: float, points: tuple[NED, ...], reason: str,
                replan: bool) -> None:
        self._add({"t_s": now, "kind": "path", "reason": reason, "replan": replan,
                   "points": [[round(float(v), 3) for v in p] for p in points]})

    def on_replan_flown(self, latency_s: float) -> None:
        self._add({"t_s": self.clock(), "kind": "replan_flown", "latency_s": latency_s})

    def on_brake(self, now: float, latency_s: float) -> None:
        self._add({"t_s": now, "kind": "brake", "latency_s": latency_s})

    def on_failure(self, now: float, failed: PlanFailed) -> None:
        detail = failed.failure.detail
        self._add({"t_s": now, "kind": "failure", "failure": failed.failure.kind.value,
                   "detail": detail})

    def on_health(self, now: float, action: str, reasons: tuple[str, ...]) -> None:
        self._add(health_event(now, action, reasons))

    def close(self, timeout_s: float = 2.0) -> None:
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)
        self._thread.join(timeout_s)
        if self.dropped:
            log.warning("recording: %d flight events dropped, the disk was too slow",
                        self.dropped)

    def _add(self, event: dict[str, Any]) -> None:
        try:
            self._queue.put_nowait(event)
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        try:
            while (event := self._queue.get()) is not None:
                self._file.write(json.dumps(event) + "\n")
                self._file.flush()
        except (OSError, ValueError) as err:  # only the recording may stop, never the flight
            log.error("recording: flight events stopped, the flight goes on: %s", err)
        finally:
            with contextlib.suppress(OSError):
                self._file.close()


def read_events(folder: str | Path) -> list[dict[str, Any]]:
    """The events of a recording folder, in order; [] when it has none (a recording made
    before the daemon wrote them, or a flight log)."""
    path = Path(folder) / EVENTS
    if not path.exists():
        return []
    events = []
    for line in path.read_text("utf-8").splitlines():
        with contextlib.suppress(ValueError):
            event = json.loads(line)
            if isinstance(event, dict) and isinstance(event.get("t_s"), int | float):
                events.append(event)
    return events
