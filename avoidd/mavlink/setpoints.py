"""SET_POSITION_TARGET_LOCAL_NED as ArduPilot Copter accepts it.

MAVLink POSITION_TARGET_TYPEMASK: a set bit means "ignore this field". ArduPilot accepts
position, velocity, position+velocity and position+velocity+acceleration, with yaw or yaw rate
alongside; yaw or yaw rate alone is rejected, and frames other than 1, 7, 8, 9 stop the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

IGNORE_POSITION = 0b000000000111
IGNORE_VELOCITY = 0b000000111000
IGNORE_ACCEL = 0b000111000000
IGNORE_YAW = 0b010000000000
IGNORE_YAW_RATE = 0b100000000000

MASK_POSITION = IGNORE_VELOCITY | IGNORE_ACCEL | IGNORE_YAW | IGNORE_YAW_RATE  # 3576
MASK_POSITION_VELOCITY = IGNORE_ACCEL | IGNORE_YAW | IGNORE_YAW_RATE  # 3520
MASK_POSITION_VELOCITY_YAW = IGNORE_ACCEL | IGNORE_YAW_RATE  # 2496
MASK_POSITION_YAW = IGNORE_VELOCITY | IGNORE_ACCEL | IGNORE_YAW_RATE  # 2552
MASK_VELOCITY = IGNORE_POSITION | IGNORE_ACCEL | IGNORE_YAW | IGNORE_YAW_RATE  # 3527
MASK_VELOCITY_YAW = IGNORE_POSITION | IGNORE_ACCEL | IGNORE_YAW_RATE  # 2503


@dataclass(frozen=True)
class Setpoint:
    """A target in local NED (metres, m/s); `yaw_rad` clockwise from north, None = keep.

    `velocity_ned` None sends a position alone, which ArduPilot flies to at its own
    WPNAV speed (the thesis's method); zero velocity is a hold at the position.
    `position_ned` None sends a velocity, with `yaw_rad` or keeping the yaw: the target
    ArduPilot's simple avoidance limits in GUIDED (`avoidd.guidance.velocity_targets`), and
    which GUID_TIMEOUT stops if the stream ends. Zero velocity and no yaw is the failsafe
    hold, which trusts no position (it may be the stale input)."""

    position_ned: tuple[float, float, float] | None
    velocity_ned: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        if self.position_ned is None and self.velocity_ned is None:
            raise ValueError("a velocity setpoint needs a velocity")

    @property
    def type_mask(self) -> int:
        if self.position_ned is None:
            return MASK_VELOCITY if self.yaw_rad is None else MASK_VELOCITY_YAW
        if self.velocity_ned is None:
            return MASK_POSITION if self.yaw_rad is None else MASK_POSITION_YAW
        return MASK_POSITION_VELOCITY if self.yaw_rad is None else MASK_POSITION_VELOCITY_YAW

    def is_finite(self) -> bool:
        values = (*(self.position_ned or ()), *(self.velocity_ned or ()), self.yaw_rad or 0.0)
        return all(math.isfinite(v) for v in values)


def encode_setpoint(mav: mavlink.MAVLink, sp: Setpoint, time_boot_ms: int,
                    target_system: int, target_component: int) -> MAVLinkMessage:
    if not sp.is_finite():
        raise ValueError(f"refusing to send a non-finite setpoint: {sp}")
    n, e, d = sp.position_ned or (0.0, 0.0, 0.0)
    vn, ve, vd = sp.velocity_ned or (0.0, 0.0, 0.0)
    return mav.set_position_target_local_ned_encode(
        time_boot_ms & 0xFFFFFFFF, target_system, target_component,
        mavlink.MAV_FRAME_LOCAL_NED, sp.type_mask,
        n, e, d, vn, ve, vd, 0.0, 0.0, 0.0,
        sp.yaw_rad if sp.yaw_rad is not None else 0.0, 0.0,
    )
