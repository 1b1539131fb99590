"""How fast the vehicle reacts to what moves: from a moving obstacle coming into the camera's
view and range to the first brake or replan after it, for each mover that came close.

A mover that stays far from the vehicle needs no reaction, so only those that come within
`THREAT_M` of the vehicle (centre to centre, less both boxes' half widths) count; a mover met
with no brake or replan between its entering the view and its closest approach counts as
never reacted to (infinite), so a p95 cannot hide it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from avoidd.sim.track import TrackSample
from avoidd.sim.world import World

THREAT_M = 1.0
_STEP_S = 0.02
# A contact with a mover counts as seen when the mover was in the camera's view and range
# at some time in this long before it.
SEEN_BEFORE_S = 2.0


def _visible(rel: np.ndarray, yaw: np.ndarray, range_m: float,
             half_fov_rad: tuple[float, float]) -> np.ndarray:
    """Per sample: the mover (at `rel`, NED from the vehicle) is within the camera's range
    and horizontal and vertical half fields of view, the camera looking along `yaw`."""
    dist = np.linalg.norm(rel, axis=1)
    bearing = np.abs(np.remainder(np.arctan2(rel[:, 1], rel[:, 0]) - yaw + math.pi,
                                  2 * math.pi) - math.pi)
    elevation = np.abs(np.arctan2(-rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
    return (dist <= range_m) & (bearing <= half_fov_rad[0]) & (elevation <= half_fov_rad[1])


def unseen_contacts(track: Sequence[TrackSample], world: World, clearance_of,
                    range_m: float, half_fov_rad: tuple[float, float]) -> tuple[int, int]:
    """(contacts with movers the camera had in view within SEEN_BEFORE_S before, contacts
    with movers it had not: from behind or beside). `clearance_of(sample, mover_name)`
    gives the airframe's clearance from one mover at a sample."""
    samples = [s for s in track if s.armed and not s.landed]
    seen_n = unseen_n = 0
    if not samples or not world.spec.moving:
        return 0, 0
    times = np.array([s.t_s for s in samples])
    pos = np.array([(s.north_m, s.east_m, s.down_m) for s in samples])
    yaw = np.array([s.yaw_rad for s in samples])
    for mover in world.spec.moving:
        hit = next((i for i, s in enumerate(samples) if clearance_of(s, mover.name) < 0.0),
                   None)
        if hit is None:
            continue
        before = np.flatnonzero((times >= times[hit] - SEEN_BEFORE_S) & (times <= times[hit]))
        rel = np.array([world.moving_positions(samples[i].t_s)[mover.name] for i in before]) \
            - pos[before]
        if _visible(rel, yaw[before], range_m, half_fov_rad).any():
            seen_n += 1
        else:
            unseen_n += 1
    return seen_n, unseen_n


def reaction_times_s(track: Sequence[TrackSample], world: World, events_s: Sequence[float],
                     range_m: float, half_fov_rad: tuple[float, float],
                     vehicle_half_m: float) -> list[float]:
    """Per mover that came within THREAT_M: seconds from entering the camera's view (range,
    horizontal and vertical half fields of view, the camera looking along the yaw) to the
    first of `events_s` (brakes and replans) at or after that."""
    samples = [s for s in track if s.armed]
    if not samples or not world.spec.moving:
        return []
    times = np.array([s.t_s for s in samples])
    keep = np.concatenate([[True], np.diff(np.floor(times / _STEP_S)) > 0])
    samples = [s for s, k in zip(samples, keep) if k]
    pos = np.array([(s.north_m, s.east_m, s.down_m) for s in samples])
    yaw = np.array([s.yaw_rad for s in samples])
    events = np.sort(np.asarray(events_s, float))
    out = []
    for mover in world.spec.moving:
        centres = np.array([world.moving_positions(s.t_s)[mover.name] for s in samples])
        rel = centres - pos
        gap = np.hypot(rel[:, 0], rel[:, 1]) - _half_width(mover) - vehicle_half_m
        seen = _visible(rel, yaw, range_m, half_fov_rad)
        close = np.flatnonzero(gap <= THREAT_M)
        if not len(close):
            continue
        threat = close[0]
        entered = np.flatnonzero(seen[:threat + 1])
        if not len(entered):
            continue  # came close unseen (from behind or the side): no reaction is due
        # The last time it came into view before coming close.
        runs = np.flatnonzero(np.diff(np.concatenate([[False], seen[:threat + 1]])
                                      .astype(int)) == 1)
        t_in = samples[runs[-1]].t_s if len(runs) else samples[entered[0]].t_s
        t_close = samples[int(np.argmin(gap))].t_s  # its closest approach
        after = events[events >= t_in - 1e-9]
        out.append(float(after[0] - t_in) if len(after) and after[0] <= max(t_close, t_in)
                   else math.inf)
    return out


def _half_width(mover) -> float:
    """Half the larger horizontal size of a mover's shape (box, cylinder or sphere)."""
    shape = mover.shape
    size = getattr(shape, "size_m", None)
    if size is not None:
        return max(size[0], size[1]) / 2
    return float(getattr(shape, "radius_m", 0.0))
