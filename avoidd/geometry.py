"""Frames and rigid transforms shared by the camera model, the perception pipeline and the map.

Conventions (every function says which it takes):
- world: local NED, metres from the EKF origin (what LOCAL_POSITION_NED reports);
- body: FRD (x forward, y right, z down), origin at the vehicle's reference point;
- camera: the optical frame of OpenCV and RealSense (x right, y down, z forward along the
  optical axis), origin at the depth camera's centre.
A `Pose` maps points from its child frame into its parent frame: p_parent = R @ p_child + t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A point or vector in local NED, metres: what planning, guidance and the mission pass around.
NED = tuple[float, float, float]

# Columns are the camera axes seen in the body frame, for a camera looking forward, level.
CAMERA_TO_BODY_FORWARD = np.array([[0.0, 0.0, 1.0],
                                   [1.0, 0.0, 0.0],
                                   [0.0, 1.0, 0.0]])


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R (parent <- child) for aerospace ZYX Euler angles: yaw about z, then pitch, then roll.

    For the vehicle, parent = world NED and child = body FRD, as ArduPilot's ATTITUDE gives.
    """
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([
        [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
        [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
        [-sp, sr * cp, cr * cp],
    ])


def euler_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """Inverse of `rotation_from_euler`: (roll, pitch, yaw) in radians."""
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


@dataclass(frozen=True)
class Pose:
    """A rigid transform child -> parent: `rotation` (3x3) and `translation` (3,) in metres."""

    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def from_euler(cls, position: tuple[float, float, float], roll_rad: float, pitch_rad: float,
                   yaw_rad: float) -> Pose:
        return cls(rotation_from_euler(roll_rad, pitch_rad, yaw_rad),
                   np.asarray(position, dtype=float))

    @classmethod
    def identity(cls) -> Pose:
        return cls(np.eye(3), np.zeros(3))

    def compose(self, child: Pose) -> Pose:
        """self * child: maps child's child frame into self's parent frame."""
        return Pose(self.rotation @ child.rotation,
                    self.rotation @ child.translation + self.translation)

    def inverse(self) -> Pose:
        rt = self.rotation.T
        return Pose(rt, -rt @ self.translation)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform (N, 3) points from the child frame to the parent frame."""
        return points @ self.rotation.T + self.translation


def camera_mount(position_body_m: tuple[float, float, float], roll_deg: float = 0.0,
                 pitch_deg: float = 0.0, yaw_deg: float = 0.0) -> Pose:
    """Camera -> body for a camera at `position_body_m` (FRD), turned from looking straight
    forward by yaw (right positive), pitch (up positive) and roll, in degrees."""
    turn = rotation_from_euler(math.radians(roll_deg), math.radians(pitch_deg),
                               math.radians(yaw_deg))
    return Pose(turn @ CAMERA_TO_BODY_FORWARD, np.asarray(position_body_m, dtype=float))
