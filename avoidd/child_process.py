"""What the daemon's child processes (perception, planner) share: a queue read without
blocking, and a stop that asks first and kills only a child that does not listen."""

from __future__ import annotations

import multiprocessing as mp
import queue
from typing import Any


def drain(q: mp.Queue) -> list[Any]:
    """Every item waiting in `q`, oldest first, without blocking."""
    items = []
    while True:
        try:
            items.append(q.get_nowait())
        except queue.Empty:
            return items


def stop_child(proc: mp.process.BaseProcess, stop: Any, timeout_s: float) -> None:
    """Set `stop`, wait `timeout_s` for `proc` to exit, then kill it."""
    stop.set()
    proc.join(timeout_s)
    if proc.is_alive():
        proc.kill()
        proc.join(1.0)
