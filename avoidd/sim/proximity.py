"""ArduPilot Copter's simple avoidance fed by OBSTACLE_DISTANCE, as its documentation and
behaviour describe it (our own implementation), so the companion's backstop stream is tested.

What is modelled (ArduPilot parameter in brackets):
- the proximity backend for MAVLink (PRX1_TYPE = 2): each message's valid sectors (not 0, not
  UINT16_MAX, within [min_distance, max_distance]) fill 8 body-frame faces of 45 degrees
  (face 0 centred on the nose) with their nearest reading; a face with none is cleared. The
  message's frame field is not read: ArduPilot takes OBSTACLE_DISTANCE as body-relative.
  With no message for 0.5 s the sensor has no data and nothing is avoided;
- each face's distance is low-pass filtered (PRX_FILT, 0.25 Hz by default), restarting when
  the face had no reading for a second. At 0.25 Hz the filter lags about 0.6 s: at 3 m/s
  the boundary reads ~2 m too far and the vehicle runs through the margin, so set PRX_FILT
  to 0 (off) or 1 Hz or more. The boundary has a point on every face edge at the nearer of
  the two faces beside it, never nearer than 0.6 m (so AVOID_MARGIN must exceed that), and
  a face next to a lone valid one wraps it (a "cup"); each face near a reading is an
  obstacle: the segment between its two edge points;
- simple avoidance (AVOID_ENABLE with bit 1, UseProximitySensor; AVOID_BEHAVE = 0, slide,
  the Copter default): the commanded horizontal velocity toward the closest point of each
  segment is limited to the square-root-controller speed that stops AVOID_MARGIN short of it,
  with the position controller's gain and a deceleration of at most 1 m/s^2 (ArduPilot caps
  the acceleration it plans avoidance with there). Obstacles are kept in the body frame and
  turned with the vehicle's current heading, as ArduPilot does.
Not modelled: backing away inside the margin (AVOID_BACKUP_SPD), AVOID_ACCEL_MAX smoothing
(the simulator's jerk-limited reference smooths anyway), stop behaviour, fences, upward
avoidance, the non-GPS modes.

Where ArduPilot applies it, and so the simulator: in GUIDED only to velocity (and velocity +
acceleration) targets. Position and position + velocity targets, which avoidd streams, are
not limited: ArduPilot's GUIDED position controllers do not call simple avoidance. LOITER
limits only the pilot's stick velocity, which the simulator has none of.
`SimOptions.avoid_position_targets` also limits GUIDED position targets: what the backstop
would do if they were, not what ArduPilot does.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from avoidd.mavlink.codec import MAVLinkMessage
from avoidd.sim.shaping import sqrt_controller

FACES = 8
FACE_DEG = 360.0 / FACES
TIMEOUT_S = 0.5  # no OBSTACLE_DISTANCE for this long: the sensor has no data
FILTER_RESET_S = 1.0  # a face unseen this long restarts its filter at the new reading
ACCEL_CAP_M_S2 = 1.0  # the most deceleration simple avoidance plans with
FAR_M = 100.0  # a boundary point with no reading near it
BOUNDARY_MIN_M = 0.6  # boundary points are never nearer than this

VelocityLimit = Callable[[np.ndarray], np.ndarray]


class Proximity:
    """The latest OBSTACLE_DISTANCE as ArduPilot's 8-face boundary, and the velocity limit."""

    def __init__(self, margin_m: float, filter_hz: float, gain: float,
                 accel_m_s2: float) -> None:
        self.margin_m = margin_m
        self.filter_hz = filter_hz
        self.gain = gain
        self.accel_m_s2 = min(accel_m_s2, ACCEL_CAP_M_S2)
        self.valid = np.zeros(FACES, dtype=bool)
        self.distance_m = np.full(FACES, FAR_M)  # filtered
        self._face_seen_s = np.full(FACES, -math.inf)
        self.last_message_s = -math.inf
        self.messages = 0

    def handle(self, msg: MAVLinkMessage, now: float) -> None:
        """One OBSTACLE_DISTANCE, received at `now`."""
        increment = msg.increment_f if msg.increment_f != 0 else float(msg.increment)
        if increment == 0:
            return  # no sector width: ArduPilot drops the message
        count = min(int(360.0 / abs(increment) + 0.5), len(msg.distances))
        self.last_message_s = now
        self.messages += 1
        nearest = np.full(FACES, math.inf)
        touched = np.zeros(FACES, dtype=bool)
        for j in range(count):
            face = _face(j * increment + msg.angle_offset)
            touched[face] = True
            cm = msg.distances[j]
            if cm in (0, 0xFFFF) or not msg.min_distance <= cm <= msg.max_distance:
                continue
            nearest[face] = min(nearest[face], cm * 0.01)
        for face in np.flatnonzero(touched):
            if math.isfinite(nearest[face]):
                self._set_face(face, float(nearest[face]), now)
            else:
                self.valid[face] = False

    def healthy(self, now: float) -> bool:
        return now - self.last_message_s <= TIMEOUT_S

    def obstacles_body(self, now: float) -> np.ndarray:
        """(M, 2) body-frame (forward, right) vectors to the closest point of each obstacle
        segment; none when the data are stale."""
        if not self.healthy(now) or not self.valid.any():
            return np.empty((0, 2))
        edges = self._edge_distances()
        out = []
        for face in range(FACES):
            if not (self.valid[face - 1] or self.valid[face] or self.valid[(face + 1) % FACES]):
                continue
            a = _unit((face - 0.5) * FACE_DEG) * edges[face - 1]
            b = _unit((face + 0.5) * FACE_DEG) * edges[face]
            out.append(_closest_to_origin(a, b))
        return np.array(out) if out else np.empty((0, 2))

    def limiter(self, yaw_rad: float, now: float) -> VelocityLimit | None:
        """The velocity limit at `now` for a vehicle heading `yaw_rad`; None with no data."""
        obstacles = self.obstacles_body(now)
        if len(obstacles) == 0:
            return None
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        ned = obstacles @ np.array([[c, s], [-s, c]])  # body (fwd, right) -> (north, east)
        return lambda vel_ned: limit_velocity(vel_ned, ned, self.margin_m, self.gain,
                                              self.accel_m_s2)

    def _set_face(self, face: int, distance_m: float, now: float) -> None:
        dt = now - self._face_seen_s[face]
        if dt < FILTER_RESET_S and self.filter_hz > 0:
            alpha = dt / (dt + 1.0 / (2.0 * math.pi * self.filter_hz))
            self.distance_m[face] += alpha * (distance_m - self.distance_m[face])
        else:
            self.distance_m[face] = distance_m
        self._face_seen_s[face] = now
        self.valid[face] = True

    def _edge_distances(self) -> np.ndarray:
        """Distance of the boundary point on edge e, between faces e and e + 1."""
        out = np.full(FACES, FAR_M)
        for e in range(FACES):
            beside = [f % FACES for f in (e, e + 1) if self.valid[f % FACES]]
            if not beside:  # the cup: a valid face one further on either side
                beside = [f % FACES for f in (e - 1, e + 2) if self.valid[f % FACES]]
            if beside:
                out[e] = max(min(self.distance_m[f] for f in beside), BOUNDARY_MIN_M)
        return out


def limit_velocity(vel_ned: np.ndarray, obstacles_ne: np.ndarray, margin_m: float,
                   gain: float, accel_m_s2: float) -> np.ndarray:
    """`vel_ned` with its horizontal component toward each obstacle cut to the speed that
    stops `margin_m` short of it (slide: the rest of the velocity is kept)."""
    speed = float(np.linalg.norm(vel_ned))
    if speed < 1e-9:
        return vel_ned
    out = np.array(vel_ned, dtype=float)
    margin_xy = margin_m * math.hypot(out[0], out[1]) / speed
    for obstacle in obstacles_ne:
        distance = math.hypot(obstacle[0], obstacle[1])
        if distance < 1e-9:
            continue
        toward = obstacle / distance
        allowed = sqrt_controller(max(distance - margin_xy, 0.0), gain, accel_m_s2)
        along = float(out[:2] @ toward)
        if along > allowed:
            out[:2] += toward * (allowed - along)
    return out


def _face(angle_deg: float) -> int:
    return int(((angle_deg % 360.0) + FACE_DEG / 2) // FACE_DEG) % FACES


def _unit(angle_deg: float) -> np.ndarray:
    a = math.radians(angle_deg)
    return np.array([math.cos(a), math.sin(a)])


def _closest_to_origin(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = float(np.clip(-(a @ ab) / (ab @ ab), 0.0, 1.0)) if ab @ ab > 0 else 0.0
    return a + t * ab
