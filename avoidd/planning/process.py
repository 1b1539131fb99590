"""The planner process: the Replanner beside the MAVLink and perception processes.

OMPL's solve holds the GIL for its whole budget, so planning gets its own process, like
perception: the setpoint loop never waits for a plan. The daemon forwards map exports
through one queue and the sequencer's requests and progress through another; updates come
back through a third. A map waiting cuts a refinement short, so a blocked path never waits
for the optimiser. The process exits when the daemon dies, and clears its Python<->C++
references before exit so nanobind reports no leaks.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import multiprocessing as mp
import os
import queue
from collections.abc import Callable
from typing import Any

from avoidd.child_process import die_with_parent, drain, stop_child
from avoidd.clock import Clock
from avoidd.geometry import NED
from avoidd.log_setup import setup_logging
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.replanner import Replanner, Update

log = logging.getLogger(__name__)

_WAIT_S = 0.01


def planner_main(make_replanner: Callable[[], Replanner], maps: mp.Queue, inbox: mp.Queue,
                 outbox: mp.Queue, stop, clock: Clock, log_level: str = "INFO",
                 alive=None) -> None:
    """The process's loop; `alive` (a shared double) gets the clock's time every turn, so a
    planner stuck in a solve or gone shows as silent to the daemon's health check."""
    die_with_parent()
    setup_logging(log_level, "planner")
    from avoidd.planning.ompl_log import route_ompl_log

    route_ompl_log()
    replanner = make_replanner()
    replanner.interrupt = lambda: not maps.empty()
    parent = os.getppid()
    try:
        while not stop.is_set():
            if os.getppid() != parent:
                log.warning("the daemon is gone: the planner stops")
                break
            if alive is not None:
                alive.value = clock.now()
            _drain(maps, inbox, replanner, wait=not replanner.has_work)
            for update in replanner.step(clock.now()):
                with contextlib.suppress(queue.Full):
                    outbox.put_nowait(update)
    finally:
        replanner.close()
        del replanner
        gc.collect()


def _drain(maps: mp.Queue, inbox: mp.Queue, replanner: Any, wait: bool = True) -> None:
    """Apply every message waiting (with `wait`, blocking briefly for the first control
    message when no map waits): requests and cancels in order, then the newest progress and
    map. No wait while work is pending: the replan that follows a brake must not sit out
    the wait."""
    exports = drain(maps)
    messages = drain(inbox)
    if wait and not exports and not messages:
        with contextlib.suppress(queue.Empty):
            messages = [inbox.get(timeout=_WAIT_S)] + drain(inbox)
        exports = drain(maps)
    for kind, *args in messages:
        if kind == "request":
            replanner.request(*args)
        elif kind == "cancel":
            replanner.cancel()
        elif kind == "progress":
            replanner.progress(*args)
    if exports:
        replanner.on_map(exports[-1])


class PlannerProcess:
    """The daemon's PlanningPort: sends to the planner process, never blocks."""

    def __init__(self, make_replanner: Callable[[], Replanner], clock: Clock,
                 log_level: str = "INFO") -> None:
        """`make_replanner` runs in the child (it imports OMPL there), so it must pickle:
        e.g. functools.partial(settings_from_config.make_replanner, config)."""
        self._ctx = mp.get_context("spawn")
        self._args = (make_replanner, clock, log_level)
        self._heard = self._ctx.Value("d", -math.inf, lock=False)
        self._maps: mp.Queue = self._ctx.Queue(maxsize=8)
        self._inbox: mp.Queue = self._ctx.Queue(maxsize=64)
        self._outbox: mp.Queue = self._ctx.Queue(maxsize=64)
        self._stop = self._ctx.Event()
        self._proc = self._process()

    def _process(self) -> mp.Process:
        make_replanner, clock, log_level = self._args
        return self._ctx.Process(target=planner_main, name="avoidd-planner", daemon=True,
                                 args=(make_replanner, self._maps, self._inbox, self._outbox,
                                       self._stop, clock, log_level, self._heard))

    def start(self) -> None:
        self._proc.start()

    @property
    def alive(self) -> bool:
        return self._proc.is_alive()

    @property
    def last_heard_s(self) -> float | None:
        """When the planner's loop last went round (None: not yet)."""
        heard = self._heard.value
        return None if math.isinf(heard) else heard

    def rebuild(self, make_replanner: Callable[[], Replanner]) -> None:
        """A new planner process made by `make_replanner` (its settings were changed)."""
        self._args = (make_replanner, *self._args[1:])
        self.restart()

    def restart(self) -> None:
        """A new planner process in place of a crashed or stuck one (health asks for it).
        What the old one owed is dropped: the sequencer plans its leg anew."""
        stop_child(self._proc, self._stop, 1.0)
        for q in (self._maps, self._inbox, self._outbox):
            drain(q)
        self._stop.clear()
        self._heard.value = -math.inf
        self._proc = self._process()
        self._proc.start()

    def _send(self, *message: object) -> None:
        try:
            self._inbox.put_nowait(message)
        except queue.Full:
            log.warning("planner busy: dropped a %s message", message[0])

    def submit_map(self, export: MapExport, now: float) -> None:
        try:
            self._maps.put_nowait(export)
        except queue.Full:
            log.warning("planner busy: dropped a map")

    def request(self, leg_id: int, start: NED, goal: NED, now: float) -> None:
        self._send("request", leg_id, start, goal)

    def cancel(self) -> None:
        self._send("cancel")

    def progress(self, reference: NED, vehicle: NED, velocity: NED, now: float) -> None:
        self._send("progress", reference, vehicle, velocity, now)

    def ready(self, now: float) -> bool:
        return not self._outbox.empty()

    def poll(self, now: float) -> list[Update]:
        return drain(self._outbox)

    def stop(self, timeout_s: float = 3.0) -> None:
        stop_child(self._proc, self._stop, timeout_s)
