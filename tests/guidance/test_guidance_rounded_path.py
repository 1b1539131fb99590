"""Rounded corners and the smooth follower on arbitrary polylines: the reference stays within
the corner cut of the path, turns without jumps, respects the accel limit, and arrives."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avoidd.guidance.path_follower import FollowerLimits, PathFollower
from avoidd.guidance.rounded_path import RoundedPath, corner_radius
from avoidd.planning.base import Path
from avoidd.planning.polyline import project

DT = 0.05

_coord = st.floats(-15, 15, allow_nan=False).map(lambda x: round(x, 2))
_points = st.lists(st.tuples(_coord, _coord, st.floats(-8, -1).map(lambda x: round(x, 2))),
                   min_size=2, max_size=7)


def test_corner_radius_is_bounded_by_the_segments_and_the_cut():
    assert corner_radius(math.pi / 2, 10.0, 0.1) == pytest.approx(0.1 / (math.sqrt(2) - 1))
    assert corner_radius(math.pi / 2, 0.2, 0.1) == pytest.approx(0.1)  # half the segment
    assert corner_radius(0.0, 10.0, 0.1) == math.inf
    assert corner_radius(math.pi, 10.0, 0.1) == 0.0


def test_arc_lengths_map_both_ways_and_the_arc_joins_both_segments():
    curve = RoundedPath(((0, 0, 0), (10, 0, 0), (10, 10, 0)), max_cut_m=0.1)
    r = 0.1 / (math.sqrt(2) - 1)
    assert curve.length_m == pytest.approx(20.0)
    assert curve.curve_m == pytest.approx(20.0 - 2 * r + r * math.pi / 2)
    for s in (0.0, 5.0, 10.0 - r, 10.0, 10.0 + r / 2, 15.0, 20.0):
        assert curve.to_poly(curve.to_curve(s)) == pytest.approx(s)
    start, t0 = curve.at(curve.to_curve(10.0 - r))
    end, t1 = curve.at(curve.to_curve(10.0 + r))
    assert start == pytest.approx((10.0 - r, 0, 0)) and t0 == pytest.approx((1, 0, 0))
    assert end == pytest.approx((10.0, r, 0)) and t1 == pytest.approx((0, 1, 0), abs=1e-9)
    mid, _ = curve.at(curve.to_curve(10.0))
    assert math.dist(mid, (10, 0, 0)) == pytest.approx(0.1)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(_points)
def test_any_path_is_flown_within_limits_to_its_end(points):
    path = Path(tuple(points))
    limits = FollowerLimits(3.0, 2.0)
    follower = PathFollower(path, limits, yaw_rad=0.0)
    here = path.points[0]
    sps = []
    for _ in range(20000):
        sp = follower.step(here, DT)
        sps.append(sp)
        here = sp.position_ned
        if follower.done:
            break
    assert follower.done and sps[-1].position_ned == pytest.approx(path.points[-1])
    speeds = [math.hypot(*sp.velocity_ned) for sp in sps]
    assert max(speeds) <= 3.0 + 1e-9 and speeds[-1] == 0.0
    accels = [math.dist(a.velocity_ned, b.velocity_ned) / DT for a, b in zip(sps, sps[1:])]
    # Finite differences of the 50 Hz velocities: 1e-4 of rounding (seen: 2.00014).
    assert max(accels, default=0.0) <= 2.0 * (1 + 1e-4)
    assert max(project(path.points, sp.position_ned)[1] for sp in sps) <= 0.1 + 1e-6
    yaws = [0.0] + [sp.yaw_rad for sp in sps]
    rates = [abs(math.remainder(b - a, 2 * math.pi)) / DT for a, b in zip(yaws, yaws[1:])]
    assert max(rates) <= math.radians(90.0) + 1e-9
