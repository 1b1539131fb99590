"""How often something arrives, from the timestamps it carries: no clock of its own.

The health ladder, the planner and the speed cap ask the same of a stream (depth frames,
map exports): how long, lately, between one and the next. Two answers over the last few
intervals: the longest (`period_s`), so one late arrival counts at once for the speed cap (a
starved CPU is slow in bursts) and is forgotten once the stream has kept time again for a
few arrivals; and the median (`typical_s`), the stream's rhythm for the health ladder, which
one long gap (a dropout that ended) does not change, so a camera that drops again soon
after is judged by its usual pace, not by that gap.
"""

from __future__ import annotations

import statistics
from collections import deque

__all__ = ["Cadence"]

_KEEP = 5  # intervals remembered


class Cadence:
    """Feed it each arrival's timestamp (`seen`); the answers are None until two differ."""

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
        """The longest interval lately."""
        return max(self._gaps) if self._gaps else None

    @property
    def typical_s(self) -> float | None:
        """The median interval lately."""
        return statistics.median(self._gaps) if self._gaps else None
