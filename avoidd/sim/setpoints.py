"""SET_POSITION_TARGET_LOCAL_NED decoded the way ArduPilot Copter's GUIDED mode reads it.

MAVLink: SET_POSITION_TARGET_LOCAL_NED.type_mask bits set = field ignored (POSITION_TARGET_
TYPEMASK): 0-2 x/y/z, 3-5 vx/vy/vz, 6-8 afx/afy/afz, 9 force, 10 yaw, 11 yaw_rate.
Frames accepted: LOCAL_NED (relative to EKF origin), LOCAL_OFFSET_NED (offset from the
vehicle), BODY_NED and BODY_OFFSET_NED (offset from the vehicle, rotated by its heading;
velocities and accelerations rotated too). Yaw is absolute except in the body frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

POS_IGNORE = 0b000000000111
VEL_IGNORE = 0b000000111000
ACC_IGNORE = 0b000111000000
YAW_IGNORE = 0b010000000000
YAW_RATE_IGNORE = 0b100000000000

OFFSET_FRAMES = {mavlink.MAV_FRAME_LOCAL_OFFSET_NED, mavlink.MAV_FRAME_BODY_NED,
                 mavlink.MAV_FRAME_BODY_OFFSET_NED}
BODY_FRAMES = {mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED}
ACCEPTED_FRAMES = OFFSET_FRAMES | {mavlink.MAV_FRAME_LOCAL_NED}


class SetpointKind(Enum):
    POSITION = "position"  # with optional velocity / acceleration feed-forward
    VELOCITY = "velocity"  # with optional acceleration feed-forward
    ACCELERATION = "acceleration"
    BAD_FRAME = "bad_frame"  # ArduPilot stops and holds
    REJECTED = "rejected"  # nothing usable: ignored


@dataclass(frozen=True)
class Setpoint:
    kind: SetpointKind
    pos_ned: np.ndarray | None = None
    vel_ned: np.ndarray | None = None
    acc_ned: np.ndarray | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None


def decode_setpoint(msg: MAVLinkMessage, vehicle_pos_ned: np.ndarray,
                    vehicle_yaw_rad: float) -> Setpoint:
    """Interpret one SET_POSITION_TARGET_LOCAL_NED against the vehicle's current pose."""
    frame = msg.coordinate_frame
    if frame not in ACCEPTED_FRAMES:
        return Setpoint(SetpointKind.BAD_FRAME)
    mask = msg.type_mask
    use_pos = (mask & POS_IGNORE) == 0
    use_vel = (mask & VEL_IGNORE) == 0
    use_acc = (mask & ACC_IGNORE) == 0
    if not (use_pos or use_vel or use_acc):
        return Setpoint(SetpointKind.REJECTED)
    values = [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz]
    used = [use_pos] * 3 + [use_vel] * 3 + [use_acc] * 3
    if not all(math.isfinite(v) for v, u in zip(values, used, strict=True) if u):
        return Setpoint(SetpointKind.REJECTED)
    rotate = frame in BODY_FRAMES
    pos = vel = acc = None
    if use_pos:
        pos = _rotated(np.array([msg.x, msg.y, msg.z]), vehicle_yaw_rad, rotate)
        if frame in OFFSET_FRAMES:
            pos = pos + vehicle_pos_ned
    if use_vel:
        vel = _rotated(np.array([msg.vx, msg.vy, msg.vz]), vehicle_yaw_rad, rotate)
    if use_acc:
        acc = _rotated(np.array([msg.afx, msg.afy, msg.afz]), vehicle_yaw_rad, rotate)
    yaw = yaw_rate = None
    if not mask & YAW_IGNORE and math.isfinite(msg.yaw):
        yaw = msg.yaw + (vehicle_yaw_rad if rotate else 0.0)
    elif not mask & YAW_RATE_IGNORE and math.isfinite(msg.yaw_rate):
        yaw_rate = msg.yaw_rate
    if use_pos:
        kind = SetpointKind.POSITION
    elif use_vel:
        kind = SetpointKind.VELOCITY
    else:
        kind = SetpointKind.ACCELERATION
    return Setpoint(kind, pos, vel, acc, yaw, yaw_rate)


def _rotated(vec: np.ndarray, yaw_rad: float, rotate: bool) -> np.ndarray:
    """A body-frame (forward, right, down) vector in NED when `rotate`, else unchanged."""
    if not rotate:
        return vec
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]])
