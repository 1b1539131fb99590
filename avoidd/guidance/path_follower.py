"""Follow a path with a time-parameterised reference point.

A reference point advances along the path, its corners rounded (`rounded_path`), with a
speed profile (`speed_profile`) limited by the cruise speed, each corner's speed, the
acceleration limit (up and down), arrival at rest at the end, and the seen-free limit: the
reference can always stop short of space not known to be free, and never goes past it.
The reference never runs more than `max_lead_m` ahead of the vehicle: if the autopilot lags
(wind, a slow climb), the reference waits instead of pulling it on, and a stale position
target is never far from where the vehicle can stop. Given the vehicle's velocity, it is never
faster along the path than the vehicle by more than `speed_excess_m_s` either: if the daemon
dies, ArduPilot flies its last target on by the feed-forward for GUID_TIMEOUT, and a target
well ahead of a lagging vehicle (as while speeding up) has it speed up to the feed-forward
and then overshoot by its stopping distance from there (on SITL: killed at 1.16 m/s, the
target at 2.0 m/s, the vehicle reached 2.32 m/s and went 3.0 m). A speed cap, not a target
moved back: on a link with latency the reported position is behind, and a target placed
from it would be too, which slows the vehicle below the reference for good.
Each setpoint carries the reference position and its velocity as feed-forward, which is
what ArduPilot's position controller tracks best (type_mask position + velocity), and a yaw
turning at a limited rate toward the path a little ahead, so the camera sees where the
vehicle goes, and looks into a corner before taking it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from avoidd.guidance.rounded_path import RoundedPath
from avoidd.guidance.speed_profile import SpeedProfile, Stretch
from avoidd.guidance.yaw import heading_of, turn_toward
from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import NED, Path

_YAW_LOOKAHEAD_M = 1.0
_FREE_MARGIN_M = 0.1  # the reference stops this far short of the seen-free limit
_START_NEAR_WITHIN_M = 2.0
_END_MATCH_M = 1e-3  # a free limit this close to the end frees all of it (rounding)
# In a corner the accel limit is shared: 0.8 of it turns, 0.6 of it speeds up or brakes,
# so together they never exceed it (0.8^2 + 0.6^2 = 1).
_CORNER_LATERAL = 0.8
_CORNER_ALONG = 0.6


@dataclass(frozen=True)
class FollowerLimits:
    """`corner_cut_m`: how far inside a corner's vertex the rounded reference may pass.
    `speed_excess_m_s`: how much faster along the path than the vehicle the reference may
    be (inf: no limit; it speeds up at most `accel_m_s2` per step beyond it)."""

    speed_m_s: float
    accel_m_s2: float
    max_lead_m: float = 2.0
    yaw_rate_deg_s: float = 90.0
    corner_cut_m: float = 0.1
    speed_excess_m_s: float = math.inf


def closest_arc_length(points: tuple[NED, ...], p: NED, within_m: float) -> float:
    """Arc length of the point of the polyline's first `within_m` closest to `p`."""
    best_d, best_s, walked = math.inf, 0.0, 0.0
    for a, b in zip(points, points[1:]):
        seg = math.dist(a, b)
        if walked > within_m:
            break
        if seg > 1e-9:
            d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
            t = sum((pi - ai) * di for pi, ai, di in zip(p, a, d)) / (seg * seg)
            t = min(max(t, 0.0), min(1.0, (within_m - walked) / seg))
            dist = math.dist(p, (a[0] + d[0] * t, a[1] + d[1] * t, a[2] + d[2] * t))
            if dist < best_d:
                best_d, best_s = dist, walked + t * seg
        walked += seg
    return best_s


class PathFollower:
    def __init__(self, path: Path, limits: FollowerLimits, yaw_rad: float | None = None,
                 velocity_ned: NED = (0.0, 0.0, 0.0), start_near: NED | None = None) -> None:
        """`velocity_ned`: the vehicle's velocity now; a path started in motion (a replan,
        a changed mission) keeps the speed the vehicle has along it instead of braking.
        `start_near`: where the reference starts, projected onto the path's first 2 m (a
        replanned path begins where the old reference was when the replan was asked for)."""
        if len(path.points) < 2:
            path = Path((path.points[0], path.points[0]))
        self.path = path
        self.limits = limits
        self._curve = RoundedPath(path.points, limits.corner_cut_m)
        self.length_m = self._curve.length_m
        s0 = 0.0
        if start_near is not None:
            s0 = closest_arc_length(path.points, start_near, _START_NEAR_WITHIN_M)
        self._sc = self._curve.to_curve(s0)  # curve arc length of the reference
        self._yaw = yaw_rad
        self._free_m = math.inf
        _, tangent = self._curve.at(self._sc)
        along = sum(t * v for t, v in zip(tangent, velocity_ned))
        self._v = min(max(along, 0.0), limits.speed_m_s)  # reference speed
        self.profile = self._build_profile()

    @property
    def remaining_m(self) -> float:
        return self.length_m - self._curve.to_poly(self._sc)

    @property
    def done(self) -> bool:
        """The reference has arrived, at rest, at the end of the path."""
        return self._sc >= self._curve.curve_m - 1e-9

    def point_at(self, s: float) -> tuple[NED, NED]:
        """Reference point and unit tangent at arc length `s` of the path (the end and a
        zero tangent past it); inside a rounded corner the point is on the arc."""
        if s > self.length_m or self.length_m <= 0.0:
            return self.path.points[-1], (0.0, 0.0, 0.0)
        return self._curve.at(self._curve.to_curve(s))

    def set_speed(self, speed_m_s: float) -> None:
        if speed_m_s != self.limits.speed_m_s:
            self.limits = replace(self.limits, speed_m_s=speed_m_s)
            self.profile = self._build_profile()

    def set_free_limit(self, s_m: float) -> None:
        """Space along the path is known free up to arc length `s_m` (inf, or the path's
        length: all of it); the reference stops 0.1 m short of it."""
        if s_m != self._free_m:
            self._free_m = s_m
            self.profile = self._build_profile()

    def _build_profile(self) -> SpeedProfile:
        lim, curve = self.limits, self._curve
        a, stretches = lim.accel_m_s2, []
        for p in curve.pieces:
            if p.radius_m is None:
                stretches.append(Stretch(p.curve_start, p.curve_end, lim.speed_m_s, a))
            else:
                cap = min(lim.speed_m_s, math.sqrt(_CORNER_LATERAL * a * p.radius_m))
                stretches.append(Stretch(p.curve_start, p.curve_end, cap, _CORNER_ALONG * a))
        stop = curve.curve_m
        if self._free_m < self.length_m - _END_MATCH_M:
            stop = curve.to_curve(max(0.0, self._free_m - _FREE_MARGIN_M))
        return SpeedProfile(stretches, stop, self._sc, self._v)

    def step(self, vehicle_ned: NED, dt_s: float,
             vehicle_velocity: NED | None = None) -> Setpoint:
        """Advance the reference by `dt_s` and return the setpoint for it; with
        `vehicle_velocity` its speed is first held to `speed_excess_m_s` above the vehicle's
        speed along the path."""
        lim = self.limits
        ref, tangent = self._curve.at(self._sc)
        if math.dist(ref, vehicle_ned) > lim.max_lead_m:
            self._v = 0.0
        else:
            if vehicle_velocity is not None:
                own = sum(t * v for t, v in zip(tangent, vehicle_velocity, strict=True))
                if math.isfinite(own):
                    self._v = min(self._v, max(own, 0.0) + lim.speed_excess_m_s)
            self._sc, self._v = self.profile.step(self._sc, self._v, dt_s)
        if self.done:
            self._v = 0.0
        pos, tangent = self._curve.at(self._sc)
        vel = (tangent[0] * self._v, tangent[1] * self._v, tangent[2] * self._v)
        self._turn(dt_s)
        return Setpoint(pos, vel, self._yaw)

    def _turn(self, dt_s: float) -> None:
        """Yaw toward the path a little ahead, at the yaw-rate limit; kept once done."""
        if self.done:
            return
        ahead = min(self._curve.to_poly(self._sc) + _YAW_LOOKAHEAD_M, self.length_m)
        target = heading_of(self._curve.at(self._curve.to_curve(ahead))[1])
        if target is None:
            return
        if self._yaw is None:
            self._yaw = target
        else:
            step = math.radians(self.limits.yaw_rate_deg_s) * dt_s
            self._yaw = turn_toward(self._yaw, target, step)
