"""The leash on wandering: how a leg gets on toward its goal, and when it has wandered long
enough to give up (a planner that keeps finding paths through space that turns out blocked
sweeps along walls for minutes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.geometry import NED

# Closer by this counts as progress; a leg this much over its detour allowance gets this
# long to show progress.
_PROGRESS_M = 0.5
_DETOUR_SLACK_M = 5.0
_DETOUR_GRACE_S = 5.0


@dataclass
class Progress:
    """A leg that has got no closer by `_PROGRESS_M` for `no_progress_s`, or has flown
    `max_detour` times its straight length and got no closer for `_DETOUR_GRACE_S`, is
    lost. Time the vehicle was held back by its own slowness (`counts=False`: maps too slow
    or too old to fly on, a CPU short of time) is not time without progress: a starved
    daemon flies slower, it has not lost its way."""

    straight_m: float
    best_m: float
    best_s: float
    last: NED
    flown_m: float = 0.0
    last_s: float | None = None

    def update(self, here: NED, goal: NED, now: float, counts: bool = True) -> None:
        if not counts and self.last_s is not None:
            self.best_s += now - self.last_s
        self.last_s = now
        self.flown_m += math.dist(here, self.last)
        self.last = here
        d = math.dist(here, goal)
        if d < self.best_m - _PROGRESS_M:
            self.best_m, self.best_s = d, now

    def lost(self, now: float, max_detour: float, no_progress_s: float) -> bool:
        stuck_s = now - self.best_s
        if stuck_s >= no_progress_s:
            return True
        return (self.flown_m > max_detour * self.straight_m + _DETOUR_SLACK_M
                and stuck_s >= _DETOUR_GRACE_S)
