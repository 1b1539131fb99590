"""Reference speed along a path: caps per stretch, at rest at a stop, accel-limited both ways.

The caps are the cruise speed and each corner's speed; the stop is the path's end or the
point short of unseen space. Each stretch has its own accel limit (in a corner part of the
limit goes to turning). A backward pass gives the highest speed at each stretch's end
from which everything further on is still reachable braking at the limits, so the whole
profile is a handful of numbers per stretch, computed once per path or limit change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

_EPS_M = 1e-9
_EPS_V = 1e-9


@dataclass(frozen=True)
class Stretch:
    """Arc length `start_m` to `end_m` of a path, with a speed cap and an accel limit (along
    the path) over it."""

    start_m: float
    end_m: float
    cap_m_s: float
    accel_m_s2: float


class SpeedProfile:
    def __init__(self, stretches: Sequence[Stretch], stop_m: float, start_m: float = 0.0,
                 start_speed_m_s: float = 0.0) -> None:
        """`stretches` tile the path in order; the profile ends at rest at `stop_m`. The
        forward pass starts at `start_m` with `start_speed_m_s` (the reference now)."""
        self.stop_m = stop_m
        self.stretches = [Stretch(st.start_m, min(st.end_m, stop_m), max(st.cap_m_s, 0.0),
                                  st.accel_m_s2) for st in stretches if st.start_m < stop_m]
        n = len(self.stretches)
        self._exit = [0.0] * n  # highest speed at each stretch's end (backward pass)
        for k in range(n - 2, -1, -1):
            nxt = self.stretches[k + 1]
            self._exit[k] = _reach(nxt, self._exit[k + 1], nxt.end_m - nxt.start_m)
        self.start_m = start_m
        self._entry = [0.0] * n  # speed entering each stretch (forward pass)
        v = max(start_speed_m_s, 0.0)
        for k, st in enumerate(self.stretches):
            if st.end_m < start_m:
                continue
            from_m = max(st.start_m, start_m)
            self._entry[k] = v = min(v, st.cap_m_s)
            v = _reach(st, v, st.end_m - from_m)

    def _at(self, s: float) -> int | None:
        """The stretch holding `s`; one ending exactly at `s` counts (a stop there binds)."""
        for k, st in enumerate(self.stretches):
            if st.end_m >= s:
                return k
        return None

    def limit_at(self, s: float) -> float:
        """The highest speed at `s` from which every cap and the stop are still met."""
        k = self._at(s)
        if k is None:
            return 0.0
        st = self.stretches[k]
        return _reach(st, self._exit[k], st.end_m - s)

    def speed_at(self, s: float) -> float:
        """The reference speed at `s` for a reference starting at `start_m`, never held up."""
        k = self._at(s)
        if k is None or s < self.start_m:
            return self.limit_at(s)
        st = self.stretches[k]
        from_m = max(st.start_m, self.start_m)
        return min(self.limit_at(s), _reach(st, self._entry[k], s - from_m))

    def step(self, s: float, v: float, dt_s: float) -> tuple[float, float]:
        """Arc length and speed after `dt_s` from (`s`, `v`), integrated exactly: the motion is
        a chain of phases at +accel, at a cap, and at -accel along a braking curve, so the
        speed never changes faster than the limit. Above a lowered cap it slows at the limit;
        above the braking curve (a lowered free limit) it drops onto it at once: stopping
        short of unseen space wins over the accel limit. Past the stop it stays put."""
        t_left = dt_s
        k = self._after(s)
        for _ in range(4 * len(self.stretches) + 8):
            if k is None or t_left <= 0.0:
                break
            st, c = self.stretches[k], self._exit[k]
            a = st.accel_m_s2
            d = max(st.end_m - s, 0.0)
            braking_v = math.sqrt(c * c + 2.0 * a * d)
            v = min(v, braking_v)
            if v > st.cap_m_s + _EPS_V:  # above a lowered cap: slow down to it at the limit
                t_cap = (v - st.cap_m_s) / a
                disc = v * v - 2.0 * a * d
                t_end = (v - math.sqrt(disc)) / a if disc >= 0.0 else math.inf
                t = max(0.0, min(t_left, t_cap, t_end))
                s, v = s + v * t - 0.5 * a * t * t, v - a * t
            elif v >= braking_v - _EPS_V:
                t_end = (v - c) / a  # brake at the limit down to `c` at the stretch's end
                t = max(0.0, min(t_left, t_end))
                s, v = s + v * t - 0.5 * a * t * t, v - a * t
            elif v >= st.cap_m_s - _EPS_V:
                if v <= 0.0:
                    break
                brake_d = max(0.0, (v * v - c * c) / (2.0 * a))
                t_cruise = (d - brake_d) / v  # at the cap until braking must start
                t_end = t_cruise if brake_d <= 0.0 else math.inf
                t = max(0.0, min(t_left, t_cruise))
                s += v * t
            else:
                t_cap = (st.cap_m_s - v) / a
                t_meet = (-v + math.sqrt(0.5 * (v * v + c * c + 2.0 * a * d))) / a
                t_end = (-v + math.sqrt(v * v + 2.0 * a * d)) / a
                t = max(0.0, min(t_left, t_cap, t_meet, t_end))
                s, v = s + v * t + 0.5 * a * t * t, v + a * t
            t_left -= t
            if t >= t_end:
                s, v = st.end_m, min(max(v, 0.0), c)
                k = self._after(s)
        if k is None:
            return s, 0.0
        return s, max(v, 0.0)

    def _after(self, s: float) -> int | None:
        """The stretch the reference moves through next from `s`."""
        return next((i for i, st in enumerate(self.stretches) if st.end_m > s + _EPS_M), None)


def _reach(st: Stretch, v: float, distance_m: float) -> float:
    """The speed `distance_m` on from `v` in `st`, speeding up at its limit, within its cap."""
    return min(st.cap_m_s, math.sqrt(v * v + 2.0 * st.accel_m_s2 * max(distance_m, 0.0)))
