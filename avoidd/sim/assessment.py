"""Judge a flight against the true world: the airframe box along the true track, moving
obstacles where they were at each sample, never the map the vehicle built."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avoidd.sim.track import TrackSample
from avoidd.sim.world import World


@dataclass(frozen=True)
class Clearance:
    min_m: float  # smallest airframe-to-obstacle distance while airborne; <= 0: a collision
    at_t_s: float | None
    samples: int

    @property
    def collided(self) -> bool:
        return self.min_m <= 0.0


def airborne(track: Sequence[TrackSample], min_height_m: float = 0.3) -> list[TrackSample]:
    """Samples of the armed vehicle above `min_height_m` (take-off pad and touchdown left out:
    standing on the floor is not a collision)."""
    return [s for s in track if s.armed and not s.landed and -s.down_m > min_height_m]


def clearance(track: Sequence[TrackSample], world: World,
              airframe_half_m: Sequence[float]) -> Clearance:
    """The airframe box (level, at the true yaw) against every true obstacle and ceiling."""
    half = np.asarray(airframe_half_m, float)
    best, at = np.inf, None
    samples = airborne(track)
    for s in samples:
        d = world.box_clearance(np.array([s.north_m, s.east_m, s.down_m]), half, s.yaw_rad,
                                s.t_s)
        if d < best:
            best, at = d, s.t_s
    return Clearance(float(best), at, len(samples))


def track_length_m(track: Sequence[TrackSample]) -> float:
    p = np.array([(s.north_m, s.east_m, s.down_m) for s in track], float).reshape(-1, 3)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
