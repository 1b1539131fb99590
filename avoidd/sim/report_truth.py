"""A simulated flight's clearance to its true world, for `avoidd report --world`: the
airframe box (level, at the recorded yaw) against every true obstacle, along the true
track (SIM_STATE) when the recording has it, else along the estimate, every 0.1 s.
A world with movers is placed at the recorded times: right in memory, where the simulator
and the daemon share one clock; against `avoidd sim` only static worlds are."""

from __future__ import annotations

import numpy as np

from avoidd.report.flight import FlightRecord
from avoidd.sim.world import World

STEP_S = 0.1


def true_clearance(rec: FlightRecord, world: World, half_m: tuple[float, float, float],
                   step_s: float = STEP_S) -> np.ndarray:
    """(T, 2): t_s and metres, while armed; <= 0 where the box touches an obstacle."""
    track = rec.true_track if len(rec.true_track) else rec.track[:, :4]
    if not len(track):
        return np.zeros((0, 2))
    keep = np.zeros(len(track), bool)
    for a, b in rec.flights:
        keep |= (track[:, 0] >= a) & (track[:, 0] <= b)
    track = track[keep]
    out, next_s = [], -np.inf
    half = np.asarray(half_m, float)
    for t_s, n, e, d in track:
        if t_s < next_s:
            continue
        next_s = t_s + step_s
        yaw = 0.0
        if len(rec.yaw):  # the nearest ATTITUDE at or after: yaw wraps, so no interpolation
            yaw = float(rec.yaw[min(np.searchsorted(rec.yaw[:, 0], t_s), len(rec.yaw) - 1), 1])
        out.append((t_s, world.box_clearance(np.array([n, e, d]), half, yaw, t_s)))
    return np.array(out, float).reshape(-1, 2)
