"""Movers tracked from map to map: a walker or a runner is found with its velocity from
either side, what stands still (or is being discovered) is not a mover, one that walks out
of view is predicted on for a while, and the predicted sweep covers where it will be."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avoidd.mapping.movers import CANDIDATE_YOUNG_S, MoverTracker
from avoidd.planning.mover_sweeps import Sweeps

RES = 0.1
DT = 0.1  # maps a second: 10


def _box(lo_m, hi_m) -> np.ndarray:
    """Voxel indices of a box given in metres (NED)."""
    lo = np.floor(np.asarray(lo_m) / RES).astype(int)
    hi = np.ceil(np.asarray(hi_m) / RES).astype(int) - 1
    axes = [np.arange(a, b + 1) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _person(t: float, speed, start=(6.0, -3.0), clear_every_s=0.5) -> np.ndarray:
    """A person (0.5 x 0.5 x 1.8 m) walking at `speed` (north, east) from `start`, with the
    trail the map has not cleared yet: where it was at the last clearing, every
    `clear_every_s` (rays clear a trail in bursts, not as the person moves)."""
    v = np.asarray(speed, float)
    now = np.asarray(start) + v * t
    then = np.asarray(start) + v * (math.floor(t / clear_every_s) * clear_every_s)
    lo, hi = np.minimum(now, then) - 0.25, np.maximum(now, then) + 0.25
    return _box((lo[0], lo[1], -1.8), (hi[0], hi[1], 0.0))


def _static() -> np.ndarray:
    pole = _box((3.0, 2.0, -3.0), (3.2, 2.2, 0.0))
    wall = _box((12.0, -8.0, -3.0), (12.2, 8.0, 0.0))
    return np.concatenate([pole, wall])


def _track(times, speed=(0.0, 1.5), start=(6.0, -3.0)) -> MoverTracker:
    tracker = MoverTracker(RES)
    for t in times:
        v = np.concatenate([_person(t, speed, start), _static()])
        tracker.update(v, np.ones(len(v), int), t)
    return tracker


@pytest.mark.parametrize("speed", [(0.0, 1.5), (0.0, -1.5), (0.0, 3.0), (0.0, -3.0),
                                   (1.06, 1.06), (-2.1, 2.1)])
def test_a_walker_or_runner_from_either_side_is_a_mover_with_its_velocity(speed):
    times = np.arange(0.0, 1.2, DT)
    tracker = _track(times, speed)
    assert len(tracker.movers) == 1
    m = tracker.movers[0]
    v = np.asarray(speed)
    assert np.linalg.norm(m.velocity_m_s[:2] - v) <= 0.2 * np.linalg.norm(v) + 0.1
    # Its box's leading edge is where the person is now.
    lead = (m.hi[1] + 1) * RES if v[1] > 0 else m.lo[1] * RES
    now_e = -3.0 + v[1] * times[-1] + math.copysign(0.25, v[1])
    assert abs(lead - now_e) < 0.15


def test_it_takes_a_few_updates_and_what_stands_still_is_never_a_mover():
    assert not _track([0.0, 0.1]).movers
    assert not _track(np.arange(0.0, 3.0, DT), speed=(0.0, 0.0)).movers


def test_a_static_blob_that_flickers_or_is_being_discovered_is_never_a_mover():
    tracker = MoverTracker(RES)
    for k, t in enumerate(np.arange(0.0, 3.0, DT)):
        flicker = 0.1 * (k % 2)  # one edge in and out by a voxel
        grow = min(0.05 * k, 0.6)  # seen more of both sides as the camera nears
        v = np.concatenate([_box((5.0, 1.0, -1.5), (5.5, 1.5 + flicker, 0.0)),
                            _box((8.0 - grow, -2.0 - grow, -1.5), (8.4 + grow, -1.6 + grow, 0.0)),
                            _static()])
        tracker.update(v, np.ones(len(v), int), t)
        assert not tracker.movers, t


def test_a_mover_that_walks_out_of_view_is_predicted_on_then_dropped():
    tracker = _track(np.arange(0.0, 1.0, DT))
    last = np.concatenate([_person(0.9, (0.0, 1.5)), _static()])  # the map stops changing
    for t in np.arange(1.0, 1.75, DT):
        tracker.update(last, np.ones(len(last), int), t)
    assert len(tracker.movers) == 1
    swept = Sweeps(tracker.swept_boxes(1.7), 0.0, 0.0)
    assert swept.inside(np.array([6.0, -3.0 + 1.5 * 1.7, -0.9]))[0]  # walked on to, unseen
    for t in np.arange(1.8, 3.0, DT):
        tracker.update(last, np.ones(len(last), int), t)
    assert not tracker.movers


def test_the_predicted_sweep_covers_where_the_person_will_be_and_not_behind():
    tracker = _track(np.arange(0.0, 1.0, DT))
    swept = Sweeps(tracker.swept_boxes(0.9), 0.0, 0.0)
    for ahead in (0.0, 0.5, 1.0, 1.9):
        e = -3.0 + 1.5 * (0.9 + ahead)
        assert swept.inside(np.array([6.0, e, -0.9]))[0], ahead
    behind = np.array([6.0, -3.0 + 1.5 * 0.9 - 1.5, -0.9])
    assert not swept.inside(behind)[0]  # behind it is free: that is the way to pass
    # Two seconds ahead it is wider than the person (uncertainty), but not without bound.
    across = np.stack([np.arange(3.0, 9.0, 0.05), np.full(120, -3.0 + 1.5 * 2.8),
                       np.full(120, -0.9)], axis=1)
    width_n = swept.inside(across).sum() * 0.05
    assert 0.5 + 0.4 < width_n < 0.5 + 2.0


def test_a_track_lost_and_a_reset_forget():
    tracker = _track(np.arange(0.0, 1.0, DT))
    v = _static()[-1:]  # the wall's last voxel only: the person has gone
    tracker.update(v, np.ones(1, int), 4.0)
    assert not tracker.movers
    tracker = _track(np.arange(0.0, 1.0, DT))
    tracker.reset()
    assert not tracker.movers and not tracker.swept_boxes(1.0)


def _free_around(lo_ne, hi_ne, edge: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Seen-free leaves (first voxel, edge) from 0.4 to 2.6 m altitude over the ground box
    lo..hi (metres, NED): every height a person or the test's wall has."""
    first = _box((lo_ne[0], lo_ne[1], -2.6), (hi_ne[0], hi_ne[1], -0.4))
    first = first[np.all(first % edge == 0, axis=1)]
    return first, np.full(len(first), edge)


@pytest.mark.parametrize("seen_ahead", [False, True])
def test_a_wall_growing_into_unseen_space_is_discovered_not_moving(seen_ahead):
    """A corridor wall's far end comes into range as the vehicle flies along it: the blob
    grows one way at the vehicle's speed, like a mover's leading edge, but into space the
    camera had not seen. Had that space been seen free, the same growth is motion."""
    tracker = MoverTracker(RES)
    for t in np.arange(0.0, 1.5, DT):
        end = 2.0 + 1.5 * t
        wall = _box((1.0, 1.0, -2.5), (end, 1.3, 0.0))
        hi = 12.0 if seen_ahead else end
        free = _free_around((0.0, -1.0), (hi, 0.9))
        if seen_ahead:
            free = tuple(np.concatenate(pair) for pair in
                         zip(free, _free_around((end, 1.0), (hi, 1.3))))
        tracker.update(wall, np.ones(len(wall), int), t, *free)
    assert bool(tracker.movers) == seen_ahead


def test_a_walker_through_seen_free_space_is_a_mover_when_free_space_is_given():
    tracker = MoverTracker(RES)
    free = _free_around((0.0, -8.0), (12.0, 8.0), edge=2)
    for t in np.arange(0.0, 1.2, DT):
        v = np.concatenate([_person(t, (0.0, 1.5)), _static()])
        tracker.update(v, np.ones(len(v), int), t, *free)
    assert len(tracker.movers) == 1


def test_a_car_discovered_under_rays_that_passed_over_its_roof_is_not_moving():
    """The camera at 1 m sees a parked car's flank, then more of its front as it nears: the
    blob grows across, into columns whose space above the roof rays had seen free, but
    not at the car's own height. That is discovery, not motion."""
    tracker = MoverTracker(RES)
    over_roof = _box((6.0, -1.0, -3.0), (10.0, 3.0, -1.7))
    for k, t in enumerate(np.arange(0.0, 1.5, DT)):
        far = min(7.4 + 0.4 * k, 9.1)
        car = _box((7.0, 0.0, -1.5), (far, 2.5, 0.0))
        tracker.update(car, np.ones(len(car), int), t, over_roof, np.ones(len(over_roof), int))
        assert not tracker.movers, t


def test_a_new_low_blob_is_a_candidate_until_it_has_stood_still_and_a_pole_never_is():
    """A person first mapped at the camera's range has not moved long enough to be tracked:
    until it has stood still for a while it may be one. Something taller than a person or a
    car never walks."""
    tracker = MoverTracker(RES)
    person = _box((6.0, -3.0, -1.8), (6.5, -2.5, 0.0))
    pole = _box((5.0, 1.0, -4.0), (5.3, 1.3, 0.0))
    v = np.concatenate([person, pole])
    seen = []
    for t in np.arange(0.0, 2.0, DT):
        tracker.update(v, np.ones(len(v), int), t)
        seen.append((t, [tuple(np.round(lo, 1)) for lo, _ in tracker.candidates(t)]))
    young = [c for t, c in seen if t < CANDIDATE_YOUNG_S - 1e-6]
    old = [c for t, c in seen if t > CANDIDATE_YOUNG_S + 1e-6]
    assert all(c == [(6.0, -3.0)] for c in young)
    assert all(c == [] for c in old)
    assert not tracker.movers


def test_a_slow_walker_too_slow_to_fit_stays_a_candidate_while_it_walks_into_free_space():
    tracker = MoverTracker(RES)
    free = _free_around((0.0, -8.0), (12.0, 8.0), edge=2)
    unfitted = 0
    for t in np.arange(0.0, 3.0, DT):
        v = _person(t, (0.0, 0.4), clear_every_s=1.0)
        tracker.update(v, np.ones(len(v), int), t, *free)
        if not tracker.movers:
            unfitted += 1
            assert len(tracker.candidates(t)) == 1, t
    assert unfitted > 1.5 * CANDIDATE_YOUNG_S / DT  # longer than a standing blob would be
