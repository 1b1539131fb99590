"""How often something arrives, from the timestamps it carries: no clock of its own.

The health ladder, the planner and the speed cap all ask the same of a stream (depth frames,
map exports): how long, lately, between one and the next. The answer is the longest of the
last few intervals, so one late arrival counts at once (a starved CPU is slow in bursts) and
is forgotten once the stream has kept time again for a few arrivals.
"""

from __future__ import annotations

from collections import deque

__all__ = ["Cadence"]

_KEEP = 5  # intervals remembered


class Cadence:
    """Feed it each arrival's timestamp (`seen`); `period_s` is None until two differ."""

    def __init__(self, keep: int = _KEEP) -> None:
        self._last: float | None = None
        self._gaps: deque[float] = deque(maxlen=keep)

    def seen(self, t_s: float | None) -> None:
        """The same timestamp again is no new arrival; one going back (a restarted source)
        starts the count afresh."""
        if t_s is None or t_s == self._last:
            return
        if self._last is not None and t_s < self._last:
            self._gaps.clear()
        elif self._last is not None:
            self._gaps.append(t_s - self._last)
        self._last = t_s

    @property
    def period_s(self) -> float | None:
        return max(self._gaps) if self._gaps else None
