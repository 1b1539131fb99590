"""Frozen-frame detection: a repeated image is frozen, a noisy real one never is."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shipped_settings
from synthetic_depth import noisy_depth

from avoidd.safety.frame_freeze import FrameFreezeDetector, frame_digest
from avoidd.safety.health import Action, HealthInputs, assess
from avoidd.sensing.frame import DepthFrame, Intrinsics

SMALL = Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0, 0.001)
PERIOD_S = 1 / 30


def frame(depth: np.ndarray, t_s: float, seq: int = 0) -> DepthFrame:
    return DepthFrame.checked(np.ascontiguousarray(depth), SMALL, t_s, seq)


def scene(seed: int) -> np.ndarray:
    return noisy_depth(SMALL, seed=seed)


def feed(detector: FrameFreezeDetector, depths: list[np.ndarray], start_s: float = 10.0
         ) -> list[float]:
    """One frame per camera period, stamped and received at the same instant."""
    out = []
    for i, depth in enumerate(depths):
        t = start_s + i * PERIOD_S
        out.append(detector.update(frame(depth.copy(), t, i), t))
    return out


def test_identical_frames_for_the_limit_are_frozen_just_after_it() -> None:
    detector = FrameFreezeDetector()
    stuck = scene(1)
    frozen = feed(detector, [stuck] * 10, start_s=0.0)  # 0.3 s from the first to the last
    assert frozen[0] == 0.0  # one frame is not a repeat
    assert frozen[-1] == pytest.approx(0.3)
    assert detector.frozen_since_s == 0.0
    limits = shipped_settings.health()
    inputs = HealthInputs(link_age_s=0.1, mode_is_guided=True, pose_age_s=0.0,
                          camera_age_s=0.0, camera_frozen_s=detector.frozen_s(0.3),
                          map_age_s=0.1, planner_age_s=0.1, planner_alive=True,
                          camera_expected=True, planner_expected=True)
    assert assess(inputs, limits).ok
    later = dataclasses.replace(inputs, camera_frozen_s=detector.frozen_s(0.31))
    health = assess(later, limits)
    assert health.action is Action.HOLD
    assert health.reasons == ("camera frozen 0.31 s",)


def test_frozen_age_grows_while_no_new_frame_comes() -> None:
    detector = FrameFreezeDetector()
    feed(detector, [scene(2)] * 2)
    assert detector.frozen_s(11.0) == pytest.approx(1.0)


def test_a_single_frame_is_never_frozen() -> None:
    detector = FrameFreezeDetector()
    detector.update(frame(scene(3), 5.0), 5.0)
    assert detector.frozen_s(50.0) == 0.0  # a camera that stopped is lost, not frozen
    assert detector.frozen_since_s is None


def test_a_changed_frame_resets_and_the_new_content_counts_from_its_arrival() -> None:
    detector = FrameFreezeDetector()
    a, b = scene(4), scene(5)
    frozen = feed(detector, [a, a, a, b, b, b])
    assert frozen[2] == pytest.approx(2 * PERIOD_S)
    assert frozen[3] == 0.0
    assert frozen[5] == pytest.approx(2 * PERIOD_S)
    assert detector.frozen_since_s == pytest.approx(10.0 + 3 * PERIOD_S)


def test_one_changed_sampled_pixel_is_a_new_frame() -> None:
    detector = FrameFreezeDetector(stride=7)
    a = scene(6)
    b = a.copy()
    b.reshape(-1)[7 * 20] ^= 1  # the lowest bit of one sampled pixel
    assert feed(detector, [a, a, b])[-1] == 0.0


def test_noisy_frames_of_a_still_scene_are_never_frozen() -> None:
    detector = FrameFreezeDetector()
    frozen = feed(detector, [scene(seed) for seed in range(60)])
    assert max(frozen) == 0.0


def test_faint_noise_of_one_unit_is_enough() -> None:
    rng = np.random.default_rng(7)
    still = np.full((SMALL.height, SMALL.width), 1500, np.uint16)
    depths = [still + rng.integers(0, 2, still.shape, dtype=np.uint16) for _ in range(60)]
    assert max(feed(FrameFreezeDetector(), depths)) == 0.0


def test_blank_frames_are_not_frozen_by_content() -> None:
    """All sky: a healthy camera returns no depth every time."""
    blank = np.zeros((SMALL.height, SMALL.width), np.uint16)
    assert max(feed(FrameFreezeDetector(), [blank] * 30)) == 0.0


def test_the_same_exposure_delivered_again_is_frozen_even_blank() -> None:
    detector = FrameFreezeDetector()
    blank = np.zeros((SMALL.height, SMALL.width), np.uint16)
    for i in range(10):
        now = 20.0 + i * PERIOD_S
        detector.update(frame(blank, 20.0, i), now)  # stamp never advances
    assert detector.frozen_s(20.0 + 9 * PERIOD_S) == pytest.approx(0.3)


def test_reset_forgets_the_last_frame() -> None:
    detector = FrameFreezeDetector()
    a = scene(8)
    feed(detector, [a, a])
    detector.reset()
    assert detector.update(frame(a, 30.0), 30.0) == 0.0


def test_digest() -> None:
    a = scene(9)
    assert frame_digest(frame(a, 1.0)) == frame_digest(frame(a.copy(), 2.0))
    assert frame_digest(frame(a, 1.0)) != frame_digest(frame(scene(10), 1.0))
    assert frame_digest(frame(np.zeros_like(a), 1.0)) is None
    assert len(frame_digest(frame(a, 1.0)) or b"") == 16


def test_stride_must_be_positive() -> None:
    with pytest.raises(ValueError):
        FrameFreezeDetector(stride=0)
