"""OBSTACLE_DISTANCE for ArduPilot's proximity library (PRX1_TYPE = 2, MAVLink), so its own
simple avoidance can stop the vehicle if our planner fails.

72 sectors of 5 degrees clockwise from the nose in MAV_FRAME_BODY_FRD, sector 0 centred
straight ahead (ArduPilot places sector j at j * increment + angle_offset). Distances are cm;
UINT16_MAX is unknown and max_distance + 1 is no obstacle. ArduPilot uses increment_f when it
is non-zero; the integer increment is filled too, for receivers that only read that.
"""

from __future__ import annotations

from collections.abc import Sequence

from avoidd.mavlink.codec import MAVLinkMessage, mavlink

__all__ = ["INCREMENT_DEG", "SECTORS", "obstacle_distance_message"]

SECTORS = 72
INCREMENT_DEG = 5.0
SENSOR_TYPE = mavlink.MAV_DISTANCE_SENSOR_INFRARED  # a D4xx is active infrared stereo


def obstacle_distance_message(sectors_cm: Sequence[int], min_cm: int, max_cm: int,
                              time_usec: int) -> MAVLinkMessage:
    """The message for one frame's sectors; send it with `CompanionSession.send`.

    `time_usec`: the frame's time in microseconds (ArduPilot stamps the message on arrival,
    so any monotonic clock will do).
    """
    distances = [int(v) for v in sectors_cm]
    if len(distances) != SECTORS:
        raise ValueError(f"OBSTACLE_DISTANCE needs {SECTORS} sectors, got {len(distances)}")
    if not all(0 <= v <= 0xFFFF for v in distances):
        raise ValueError("OBSTACLE_DISTANCE sectors must be uint16 centimetres")
    if not 0 < min_cm < max_cm < 0xFFFF:
        raise ValueError(f"need 0 < min_cm < max_cm < 65535, got {min_cm} and {max_cm}")
    return mavlink.MAVLink_obstacle_distance_message(
        time_usec=int(time_usec) & 0xFFFFFFFFFFFFFFFF, sensor_type=SENSOR_TYPE,
        distances=distances, increment=int(INCREMENT_DEG), min_distance=int(min_cm),
        max_distance=int(max_cm), increment_f=INCREMENT_DEG, angle_offset=0.0,
        frame=mavlink.MAV_FRAME_BODY_FRD)
