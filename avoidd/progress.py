"""Progress of long work (benches, `avoidd replay`): done / total, elapsed and ETA.

On a terminal it is one status line redrawn in place (at most every `redraw_s`); anywhere
else (a log file, CI, a pipe) it is a plain line now and then (every `plain_every_s`) and at
the end, so a log is not flooded with carriage returns. It writes to stderr, so what the work
prints on stdout stays the work's own. `status_line` is the pure part; the class only decides
when to write.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TextIO, TypeVar

__all__ = ["Progress", "duration_text", "progress", "status_line"]

T = TypeVar("T")
_ERASE = "\r\x1b[K"  # to the line's start, then erase it


def duration_text(seconds: float) -> str:
    """A duration a person reads at a glance: 7 s, 2 min 05 s, 1 h 02 min."""
    if not math.isfinite(seconds):
        return "?"
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def status_line(label: str, done: int, total: int | None, elapsed_s: float) -> str:
    """`label done/total (pct), elapsed, ETA`; the ETA assumes the rest goes at the pace so
    far, and is left out until something is done (no pace yet) or when the total is unknown."""
    if total is None or total <= 0:
        return f"{label} {done}, {duration_text(elapsed_s)}"
    pct = 100.0 * min(done, total) / total
    text = f"{label} {done}/{total} ({pct:.0f} %), {duration_text(elapsed_s)}"
    if done >= total:
        return text + ", done"
    if done <= 0:
        return text
    return text + f", ETA {duration_text(elapsed_s / done * (total - done))}"


class Progress:
    """Call `update(done)` as work completes and `close()` at the end (or use `progress`)."""

    def __init__(self, label: str, total: int | None = None, stream: TextIO | None = None, *,
                 tty: bool | None = None, clock: Callable[[], float] = time.monotonic,
                 redraw_s: float = 0.2, plain_every_s: float = 10.0) -> None:
        """`tty`: whether `stream` is a terminal (asked of the stream unless given)."""
        self.label = label
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty and isatty())
        self.tty = tty
        self.clock = clock
        self.redraw_s = redraw_s
        self.plain_every_s = plain_every_s
        self.done = 0
        self._start_s = clock()
        self._last_write_s = -math.inf if tty else self._start_s
        self._shown = False  # a status line is on the terminal now
        self._closed = False
        self._written_done: int | None = None

    def update(self, done: int, total: int | None = None) -> None:
        """`done` items so far (of `total`, when it is first known here); writes when due."""
        self.done = done
        if total is not None:
            self.total = total
        now = self.clock()
        finished = self.total is not None and done >= self.total
        every = self.redraw_s if self.tty else self.plain_every_s
        if finished or now - self._last_write_s >= every:
            self._write(now)

    def clear(self) -> None:
        """Take the status line off the terminal, so the next line printed starts clean."""
        if self.tty and self._shown:
            self.stream.write(_ERASE)
            self.stream.flush()
            self._shown = False

    def close(self) -> None:
        """The last status, left on its own line (not repeated when it was just written)."""
        if self._closed:
            return
        self._closed = True
        if self.tty or self._written_done != self.done:
            self._write(self.clock())
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False

    def _write(self, now: float) -> None:
        line = status_line(self.label, self.done, self.total, now - self._start_s)
        if self.tty:
            self.stream.write(_ERASE + line)
            self._shown = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._last_write_s = now
        self._written_done = self.done


def progress(items: Iterable[T], total: int, label: str, **kwargs) -> Iterator[T]:
    """`items`, counting them off: the status shows while the next one is awaited and is
    taken off the terminal before each is handed out, so what the loop prints stays whole."""
    bar = Progress(label, total, **kwargs)
    bar.update(0)
    try:
        for done, item in enumerate(items, 1):
            bar.clear()
            yield item
            bar.update(done)
    finally:
        bar.close()
