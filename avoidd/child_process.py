"""What the daemon's child processes (perception, planner, the camera's renderer) share: a
queue read without blocking, a stop that asks first and kills only a child that does not
listen, and dying with the parent.

A child that notices its parent is gone and returns normally can hang for ever in
multiprocessing's exit, joining a queue's feeder thread blocked on a pipe nobody reads (one
full report fills it), and the resource tracker lives as long as any child holds its pipe:
after a kill -9 of the daemon both lived on. So a child is killed outright instead.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing as mp
import multiprocessing.connection
import os
import queue
import signal
import sys
import threading
from typing import Any

log = logging.getLogger(__name__)
PR_SET_PDEATHSIG = 1  # linux/prctl.h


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


def die_with_parent() -> None:
    """Call first thing in a spawned child: it is killed (SIGKILL) when its parent dies.

    On Linux, a parent-death signal (prctl PR_SET_PDEATHSIG), which works even while OMPL's
    solve holds the GIL; it is sent when the *thread* that started the child exits, so start
    children from the thread that lives as long as the process (the event loop's). Anywhere,
    a thread watching the parent's sentinel (a pipe that closes when the parent dies). A
    parent that died before either was set is caught by comparing the parent's pid.
    """
    parent = mp.parent_process()
    if parent is None:
        return
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            log.warning("prctl(PR_SET_PDEATHSIG) failed: %s", os.strerror(ctypes.get_errno()))
    if os.getppid() != parent.pid:
        os._exit(1)  # the parent is already gone
    threading.Thread(target=_exit_when_gone, args=(parent.sentinel,), name="parent watch",
                     daemon=True).start()


def _exit_when_gone(sentinel: int) -> None:
    multiprocessing.connection.wait([sentinel])
    os._exit(1)  # no finalizers: they could block on pipes the dead parent no longer reads
