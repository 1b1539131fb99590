"""OMPL's console messages, routed into Python logging (logger "avoidd.planning.ompl").

OMPL logs at DEBUG to stdout by default, which would flood the daemon's output. The nanobind
bindings give no way to catch its messages in Python: `ompl.util.OutputHandler` has no
constructor (subclassing it fails with "no constructor defined"), and a Python `log` on a
subclass of `OutputHandlerSTD` is never called from C++. OMPL's own `OutputHandlerFile`
does work, so it writes into an anonymous in-memory file (memfd: no disk, no socket) that
`drain()` empties after each OMPL call, re-logging every message at the level OMPL gave it
(its chatty Info lines at DEBUG). Where memfd is missing (not Linux) the fallback is
`setLogLevel(LOG_WARN)` plus `noOutputHandler()`: OMPL stays silent.
"""

from __future__ import annotations

import atexit
import logging
import os

from ompl import util as ou

LOGGER = logging.getLogger("avoidd.planning.ompl")

_LEVELS = {"Error:": logging.ERROR, "Warning:": logging.WARNING, "Info:": logging.DEBUG,
           "Debug:": logging.DEBUG}


class _Route:
    """The handler OMPL writes through and the memfd behind it; OMPL keeps a raw pointer
    to the handler, so this object lives until `_close` has taken it back."""

    def __init__(self) -> None:
        self.fd = os.memfd_create("ompl-log")
        self.handler = ou.OutputHandlerFile(f"/proc/self/fd/{self.fd}")
        ou.useOutputHandler(self.handler)

    def read(self) -> str:
        size = os.fstat(self.fd).st_size
        if not size:
            return ""
        data = os.pread(self.fd, size, 0)
        os.ftruncate(self.fd, 0)  # OMPL appends: the next message starts at 0 again
        return data.decode("utf-8", errors="replace")


_route: _Route | None = None
_installed = False


def route_ompl_log() -> None:
    """Route OMPL's messages into LOGGER (idempotent); call before using OMPL."""
    global _route, _installed
    if _installed:
        return
    _installed = True
    verbose = LOGGER.isEnabledFor(logging.DEBUG)
    ou.setLogLevel(ou.LogLevel.LOG_INFO if verbose else ou.LogLevel.LOG_WARN)
    try:
        _route = _Route()
    except (AttributeError, OSError):
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        ou.noOutputHandler()
        return
    atexit.register(_close)


def _messages(text: str) -> list[tuple[int, str]]:
    """(level, message) per OMPL message; drops the "at line N in file" lines."""
    out: list[tuple[int, str]] = []
    for line in text.splitlines():
        head, _, rest = line.partition(" ")
        if head in _LEVELS:
            out.append((_LEVELS[head], rest.strip()))
        elif line.strip().startswith("at line ") or not line.strip():
            continue
        elif out:
            out[-1] = (out[-1][0], f"{out[-1][1]} {line.strip()}")
    return out


# OMPL warnings we expect and handle: the simplifier's result is re-validated by the planner
# and dropped when invalid, so this one is news only when debugging.
# The modelled compute meter reseeds OMPL before every solve, for repeatable simulated
# flights, and OMPL says each time that reseeding is not deterministic (it is: new
# generators draw their seeds from the reseeded one).
_EXPECTED = ("Solution path may slightly touch on an invalid region",
             "Random number generation already started")


def drain() -> None:
    """Forward what OMPL logged since the last call."""
    if _route is None:
        return
    for level, message in _messages(_route.read()):
        if message.startswith(_EXPECTED):
            level = logging.DEBUG
        LOGGER.log(level, "%s", message)


def _close() -> None:
    global _route
    if _route is None:
        return
    drain()
    ou.noOutputHandler()  # before the handler goes: OMPL must not write through it
    os.close(_route.fd)
    _route = None
