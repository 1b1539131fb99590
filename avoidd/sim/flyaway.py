"""A fly-away: the true vehicle further from everything the daemon meant to fly (the mission
route and every path it planned up to then) than it can stop in. The fault suite and the
scenario suite judge it the same way, on the true track.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from avoidd.config import Config
from avoidd.sim.options import SimOptions

Point = tuple[float, float, float]


def stopping_m(speed_m_s: float, config: Config, options: SimOptions) -> float:
    """How far a vehicle at `speed_m_s` may go once the daemon stops flying it:
    v * GUID_TIMEOUT + v^2 / (2 * a_brake) + guidance.max_lead_m, braking at half the
    autopilot's acceleration limit."""
    brake = 0.5 * options.max_accel_m_s2
    return (speed_m_s * options.guid_timeout_s + speed_m_s ** 2 / (2.0 * brake)
            + config.guidance.max_lead_m)


def max_deviation(samples: Iterable[tuple[float, Sequence[float], bool]],
                  route: Sequence[Sequence[float]],
                  planned: Sequence[tuple[float, Sequence[Sequence[float]], str]]) -> float:
    """The largest distance of the true position, at each (t_s, NED position, in the air)
    sample in the air, from the mission `route` and every path planned up to then
    ((t_s, points, reason) as the flight log keeps them)."""
    paths = sorted(((t, np.asarray(points, float).reshape(-1, 3)) for t, points, _ in planned),
                   key=lambda p: p[0])
    shapes = [np.asarray(route, float).reshape(-1, 3)]
    worst, k = 0.0, 0
    for t_s, pos, flying in samples:
        while k < len(paths) and paths[k][0] <= t_s:
            shapes.append(paths[k][1])
            k += 1
        if flying:
            p = np.asarray(pos, float)
            worst = max(worst, min(_to_polyline(p, shape) for shape in shapes))
    return worst


def _to_polyline(p: np.ndarray, points: np.ndarray) -> float:
    if len(points) == 1:
        return float(np.linalg.norm(p - points[0]))
    a, b = points[:-1], points[1:]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-12)
    u = np.clip(np.sum((p - a) * ab, axis=1) / length2, 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + u[:, None] * ab - p, axis=1)))
