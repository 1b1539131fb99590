"""Shared pieces of the sensing tests: a fake clock and small frames."""

from __future__ import annotations

import numpy as np

from avoidd.sensing.frame import Intrinsics

SMALL = Intrinsics(32, 24, 30.0, 30.0, 16.0, 12.0, 0.001)


class FakeClock:
    """now() and sleep() on simulated time, so backoff and pacing cost no wall time."""

    def __init__(self, start_s: float = 100.0) -> None:
        self.t = start_s
        self.slept: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.t += max(0.0, seconds)


def random_depth(intrinsics: Intrinsics = SMALL, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 65536, size=(intrinsics.height, intrinsics.width), dtype=np.uint16)
