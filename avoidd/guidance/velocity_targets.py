"""Path setpoints as velocity targets, the position loop closed on the companion.

ArduPilot Copter applies simple avoidance (the OBSTACLE_DISTANCE backstop) in GUIDED only to
velocity targets, so with `guidance.target: velocity` each path setpoint (a reference
position, its velocity as feed-forward, a yaw) becomes a velocity and the yaw:

    v = v_ff + gain * (p_ref - p_vehicle)

The gain is kept low (1/s by default) next to the autopilot's own velocity loop, which then
tracks it as a plant, and the loop stays stable with a link round trip of 0.4 s (a phase
lag of 0.4 rad at the 1 rad/s crossover). The command is scaled down, direction kept, to
the horizontal and vertical limits: a capped climb over an obstacle still climbs along the
path rather than drifting below it.

Pure: no clock, no I/O.
"""

from __future__ import annotations

import math

from avoidd.mavlink.setpoints import Setpoint
from avoidd.planning.base import NED

# ArduPilot's WPNAV_SPEED_DN default, the slower of its vertical limits: the companion asks
# for no more than the autopilot would fly anyway.
VERTICAL_LIMIT_M_S = 1.5


def velocity_target(sp: Setpoint, vehicle_ned: NED, gain_per_s: float,
                    max_speed_xy_m_s: float,
                    max_speed_z_m_s: float = VERTICAL_LIMIT_M_S) -> Setpoint:
    """`sp` as a velocity target toward its position from `vehicle_ned`, keeping its yaw.

    Position-only targets (thesis mode: ArduPilot flies them at its own speed, there is no
    feed-forward to keep) and velocity targets (the failsafe hold) are returned unchanged.
    So is a setpoint that is not finite (the encoder refuses to send it), or all of it when
    the vehicle position is not: the autopilot then tracks the reference itself."""
    if sp.position_ned is None or sp.velocity_ned is None:
        return sp
    if not sp.is_finite() or not all(math.isfinite(v) for v in vehicle_ned):
        return sp
    v = [ff + gain_per_s * (ref - here)
         for ff, ref, here in zip(sp.velocity_ned, sp.position_ned, vehicle_ned, strict=True)]
    if not all(math.isfinite(c) for c in v):
        return sp  # an error past the float range: nothing to scale
    scale = 1.0
    horizontal = math.hypot(v[0], v[1])
    if horizontal > max_speed_xy_m_s:
        scale = max_speed_xy_m_s / horizontal
    if abs(v[2]) > max_speed_z_m_s:
        scale = min(scale, max_speed_z_m_s / abs(v[2]))
    return Setpoint(None, (v[0] * scale, v[1] * scale, v[2] * scale), sp.yaw_rad)
