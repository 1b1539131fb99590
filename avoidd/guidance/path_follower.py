"""Follow a path with a time-parameterised reference point.

A reference point advances along the path with a speed profile limited by the cruise speed,
the acceleration limit (up and down) and the distance left to the end, so the vehicle arrives
at rest. The reference never runs more than `max_lead_m` ahead of the vehicle: if the
autopilot lags (wind, a slow climb), the reference waits instead of pulling it on, and a
stale position target is never far from where the vehicle can stop.
Each setpoint carries the reference position and its velocity as feed-forward, which is
what ArduPilot's position controller tracks best (type_mask position + velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import NED, Path

_MIN_YAW_SPEED_M_S = 0.3


@dataclass(frozen=True)
class FollowerLimits:
    speed_m_s: float
    accel_m_s2: float
    max_lead_m: float = 2.0


def _sub(a: NED, b: NED) -> NED:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _norm(a: NED) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


class PathFollower:
    def __init__(self, path: Path, limits: FollowerLimits, yaw_rad: float | None = None,
                 velocity_ned: NED = (0.0, 0.0, 0.0)) -> None:
        """`velocity_ned`: the vehicle's velocity now; a path started in motion (a replan,
        a changed mission) keeps the speed the vehicle has along it instead of braking."""
        if len(path.points) < 2:
            path = Path((path.points[0], path.points[0]))
        self.path = path
        self.limits = limits
        self._seg_len = [_norm(_sub(b, a)) for a, b in zip(path.points, path.points[1:])]
        self.length_m = sum(self._seg_len)
        self._s = 0.0  # arc length of the reference
        self._yaw = yaw_rad
        _, tangent = self.point_at(0.0)
        along = sum(t * v for t, v in zip(tangent, velocity_ned))
        self._v = min(max(along, 0.0), limits.speed_m_s)  # reference speed

    @property
    def remaining_m(self) -> float:
        return self.length_m - self._s

    @property
    def done(self) -> bool:
        return self.remaining_m <= 1e-6

    def point_at(self, s: float) -> tuple[NED, NED]:
        """Point and unit tangent at arc length `s` (the end and zero tangent past it)."""
        s = min(max(s, 0.0), self.length_m)
        for a, b, seg in zip(self.path.points, self.path.points[1:], self._seg_len):
            if seg > 1e-9 and s <= seg:
                d = _sub(b, a)
                t = s / seg
                return (a[0] + d[0] * t, a[1] + d[1] * t, a[2] + d[2] * t), (
                    d[0] / seg, d[1] / seg, d[2] / seg)
            s -= seg
        return self.path.points[-1], (0.0, 0.0, 0.0)

    def set_speed(self, speed_m_s: float) -> None:
        self.limits = FollowerLimits(speed_m_s, self.limits.accel_m_s2, self.limits.max_lead_m)

    def step(self, vehicle_ned: NED, dt_s: float) -> Setpoint:
        """Advance the reference by `dt_s` and return the setpoint for it."""
        lim = self.limits
        brake_v = math.sqrt(2.0 * lim.accel_m_s2 * max(self.remaining_m, 0.0))
        target_v = min(lim.speed_m_s, brake_v)
        ref, _ = self.point_at(self._s)
        if _norm(_sub(ref, vehicle_ned)) > lim.max_lead_m:
            target_v = 0.0
        if target_v > self._v:
            self._v = min(target_v, self._v + lim.accel_m_s2 * dt_s)
        else:
            self._v = target_v
        self._s = min(self.length_m, self._s + self._v * dt_s)
        if self.done:
            self._v = 0.0
        pos, tangent = self.point_at(self._s)
        vel = (tangent[0] * self._v, tangent[1] * self._v, tangent[2] * self._v)
        if math.hypot(tangent[0], tangent[1]) * self._v > _MIN_YAW_SPEED_M_S:
            self._yaw = math.atan2(tangent[1], tangent[0])
        return Setpoint(pos, vel, self._yaw)
