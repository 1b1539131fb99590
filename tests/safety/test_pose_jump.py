"""A jump of the position estimate is told apart from noise and from real motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avoidd.safety.pose_jump import PoseJumpDetector

RATE_HZ = 30.0  # LOCAL_POSITION_NED as the daemon asks for it


def _fly(detector: PoseJumpDetector, seconds: float, t0: float = 0.0, noise_m: float = 0.0,
         step_at_s: float | None = None, step_ned=(0.0, 2.0, 0.0), seed: int = 0,
         fix_hz: float = 10.0) -> list[float]:
    """A vehicle accelerating along a curve, reported with held GPS-like noise (a new
    sample per fix) and optionally a step; returns the times the detector tripped."""
    rng = np.random.default_rng(seed)
    trips, held, next_fix = [], np.zeros(3), t0
    for k in range(int(seconds * RATE_HZ)):
        t = t0 + k / RATE_HZ
        # 3 m/s on a 5 m circle, climbing: ~1.8 m/s^2 of centripetal acceleration.
        pos = np.array([5 * math.sin(0.6 * t), 5 * (1 - math.cos(0.6 * t)), -1 - 0.1 * t])
        vel = np.array([3 * math.cos(0.6 * t), 3 * math.sin(0.6 * t), -0.1])
        if noise_m and t >= next_fix:
            held, next_fix = rng.normal(0, noise_m, 3), t + 1 / fix_hz
        reported = pos + held
        if step_at_s is not None and t >= step_at_s:
            reported = reported + np.asarray(step_ned)
        if detector.update(t, reported, vel):
            trips.append(t)
    return trips


def test_real_motion_is_not_a_jump():
    assert _fly(PoseJumpDetector(), 30.0) == []


@pytest.mark.parametrize("seed", range(5))
def test_gps_noise_of_a_third_of_a_metre_is_not_a_jump(seed):
    assert _fly(PoseJumpDetector(), 60.0, noise_m=0.3, seed=seed) == []


@pytest.mark.parametrize(("step", "within_s"), [((0.0, 2.0, 0.0), 0.05),
                                                 ((1.2, 0.0, 0.0), 0.35),
                                                 ((0.0, 0.0, -1.3), 0.35)])
def test_a_step_trips_once_and_counts_an_epoch(step, within_s):
    d = PoseJumpDetector(jump_m=1.0)
    trips = _fly(d, 10.0, step_at_s=5.0, step_ned=step)
    assert len(trips) == 1, trips
    assert 5.0 <= trips[0] <= 5.0 + within_s
    assert d.epoch == 1
    assert d.jumped_at_s == trips[0]
    assert d.last_jump_m > 1.0


def test_a_step_through_noise_still_trips():
    trips = _fly(PoseJumpDetector(), 10.0, noise_m=0.3, step_at_s=5.0, seed=3)
    assert len(trips) == 1 and 5.0 <= trips[0] <= 5.3, trips


def test_a_step_below_the_threshold_is_not_a_jump():
    assert _fly(PoseJumpDetector(jump_m=1.0), 10.0, step_at_s=5.0,
                step_ned=(0.0, 0.8, 0.0)) == []


def test_zero_switches_it_off():
    d = PoseJumpDetector(jump_m=0.0)
    assert _fly(d, 10.0, step_at_s=5.0, step_ned=(0.0, 20.0, 0.0)) == []
    assert d.epoch == 0


def test_a_gap_longer_than_the_pose_timeout_reanchors_without_a_jump():
    d = PoseJumpDetector(max_gap_s=0.5)
    d.update(0.0, (0, 0, 0), (0, 0, 0))
    d.update(0.1, (0, 0, 0), (0, 0, 0))
    # 3 s of silence, then a position far off: velocity over the gap proves nothing.
    assert not d.update(3.1, (5, 5, 0), (0, 0, 0))
    assert not d.update(3.13, (5, 5, 0), (0, 0, 0))
    assert d.epoch == 0


def test_non_finite_and_repeated_samples_are_ignored():
    d = PoseJumpDetector()
    d.update(0.0, (0, 0, 0), (0, 0, 0))
    assert not d.update(0.03, (math.nan, 0, 0), (0, 0, 0))
    assert not d.update(math.inf, (9, 9, 9), (0, 0, 0))
    assert not d.update(0.0, (9, 9, 9), (0, 0, 0))  # the same time again
    assert d.update(0.06, (0, 3, 0), (0, 0, 0))  # still anchored on the good sample


@pytest.mark.parametrize("bad", [dict(jump_m=-1.0), dict(jump_m=math.nan),
                                 dict(window_s=0.0)])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ValueError):
        PoseJumpDetector(**bad)
