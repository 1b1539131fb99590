"""The speed a vehicle may fly on maps that come late or slowly (a CPU short of time).

What the vehicle knows of the space ahead is the newest map, as it was when its last frame
was taken. Nothing newer can change what it does before the next map is acted on: it flies
blind from the map's frame until then, for the map's age when acted on plus the time
between maps (`blind_s`, or the map's age now if the next is later than that). The cap keeps
that blind stretch short: flown at the cap it is at most `budget_m`, and flown at the cap
and then braked at `brake_m_s2` it ends inside `free_ahead_m`, the space the map saw free
ahead, so the vehicle need not brake on the way before the next map says more. Pure: the
caller measures every time against its own clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MIN_CAP_M_S", "MapPace", "map_speed_cap", "range_speed_cap"]

# Never slower than this: the follower already stops short of unseen space by itself, and a
# vehicle that never moves never sees further either.
MIN_CAP_M_S = 0.1


@dataclass(frozen=True)
class MapPace:
    """The newest map as the leg's flight received it: when its last frame was taken
    (`seen_t_s`), how old it was then (`age_s`), the time between maps lately (`period_s`)
    and the space it saw free ahead of the vehicle (`free_ahead_m`)."""

    seen_t_s: float
    age_s: float
    period_s: float
    free_ahead_m: float

    def blind_s(self, now: float) -> float:
        """From the map's frame until the next map is acted on, as far as is known at `now`:
        the next is due `period_s` after this one, or, once it is later than that, it is
        not here yet."""
        return max(self.age_s + self.period_s, now - self.seen_t_s, 0.0)


def map_speed_cap(blind_s: float, free_ahead_m: float, budget_m: float,
                  brake_m_s2: float) -> float:
    """The largest speed v with v * blind_s <= budget_m and v * blind_s + v^2 / (2 *
    brake_m_s2) <= free_ahead_m, never below MIN_CAP_M_S; inf when `budget_m` is 0 (no cap)
    or nothing is blind. NaN inputs cap at the minimum (fail closed)."""
    if budget_m <= 0:
        return math.inf
    if not (blind_s >= 0 and not math.isnan(free_ahead_m) and brake_m_s2 > 0):
        return MIN_CAP_M_S
    if blind_s == 0:
        return math.inf
    by_budget = budget_m / blind_s
    free = max(free_ahead_m, 0.0)
    if math.isinf(free):
        return max(by_budget, MIN_CAP_M_S)
    return max(min(by_budget, _stops_within(free, blind_s, brake_m_s2)), MIN_CAP_M_S)


def range_speed_cap(blind_s: float, reach_m: float, brake_m_s2: float) -> float:
    """The largest speed v with v * blind_s + v^2 / (2 * brake_m_s2) <= reach_m: flown blind
    until the next map, then braked, the vehicle stops within `reach_m`, the farthest the
    camera can ever have seen ahead. The free limit the follower stops at counts unknown
    space beyond the stopping distance as free (it is re-checked as the camera sees
    more), so nothing else holds a fast vehicle to what its camera can see. Never below
    MIN_CAP_M_S; inf for an unbounded reach; NaN inputs cap at the minimum."""
    if math.isinf(reach_m) and reach_m > 0:
        return math.inf
    if not (blind_s >= 0 and reach_m == reach_m and brake_m_s2 > 0):
        return MIN_CAP_M_S
    return max(_stops_within(max(reach_m, 0.0), blind_s, brake_m_s2), MIN_CAP_M_S)


def _stops_within(free_m: float, blind_s: float, brake_m_s2: float) -> float:
    """v with v^2 / (2a) + v T = F: the positive root, written so it does not cancel for
    small F."""
    a, t = brake_m_s2, blind_s
    if free_m <= 0:
        return 0.0
    return 2.0 * free_m / (t + math.sqrt(t * t + 2.0 * free_m / a))
