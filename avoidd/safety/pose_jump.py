"""Notice a jump of the position estimate: a GPS glitch, or an EKF reset to a new fix.

A jump moves the estimate and not the vehicle, so two things go wrong at once: the autopilot
flies the real vehicle the other way to put the estimate back on the target, and every voxel
already in the map sits where the world used to be in the old frame. So a jump must become a
hold (not flown on a position) and a fresh map.

The reported velocity says how far the vehicle can really have moved (Doppler velocity is
good through a position glitch), so a reference is dead-reckoned from it, pulled slowly
toward the reported position so that integration errors do not pile up. The innovation (the
position minus the reference) is noise around zero until the estimate steps. One noisy fix
must not trip it (0.3 m of GPS noise gives single steps of over 1 m), so what is compared
with `jump_m` is the innovation's mean over `window_s`: a step shows there in half a window,
white noise averages away. A single innovation over 1.5 `jump_m` (5 sigma of 0.3 m noise)
trips at once, since every sample of delay lets the autopilot fly the vehicle further.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

__all__ = ["PoseJumpDetector"]

_PULL_S = 1.0  # the reference follows the reported position with this time constant
_AT_ONCE = 1.5  # one innovation this many jump_m trips without waiting for the mean


class PoseJumpDetector:
    """Fed every new LOCAL_POSITION_NED (autopilot time, metres, m/s); counts jumps in `epoch`.

    `jump_m` 0 switches it off. A gap longer than `max_gap_s` (the pose timeout: the health
    check holds over it anyway) re-anchors the reference without calling it a jump, since
    velocity integrated over a long gap proves little.
    """

    def __init__(self, jump_m: float = 1.0, window_s: float = 0.3,
                 max_gap_s: float = 0.5) -> None:
        if not jump_m >= 0:
            raise ValueError(f"jump_m must be >= 0, got {jump_m!r}")
        if not window_s > 0:
            raise ValueError(f"window_s must be > 0, got {window_s!r}")
        self.jump_m = jump_m
        self.window_s = window_s
        self.max_gap_s = max_gap_s
        self.epoch = 0  # one more per jump: poses of a new epoch are in a new frame
        self.jumped_at_s: float | None = None  # autopilot time of the newest jump
        self.last_jump_m = 0.0
        self._t_s: float | None = None
        self._ref = np.zeros(3)
        self._vel = np.zeros(3)
        self._window: deque[tuple[float, np.ndarray]] = deque()

    def update(self, t_s: float, position_ned, velocity_ned) -> bool:
        """True when this sample shows a jump. Non-finite samples are ignored (the health
        check's stale pose covers a stream of them)."""
        pos = np.asarray(position_ned, float)
        vel = np.asarray(velocity_ned, float)
        if not (math.isfinite(t_s) and np.isfinite(pos).all() and np.isfinite(vel).all()):
            return False
        if self._t_s is None or not 0 < t_s - self._t_s <= self.max_gap_s:
            if self._t_s is not None and t_s == self._t_s:
                return False  # the same sample again
            self._anchor(t_s, pos, vel)
            return False
        dt = t_s - self._t_s
        self._ref += 0.5 * (self._vel + vel) * dt
        innovation = pos - self._ref
        self._ref += innovation * min(1.0, dt / _PULL_S)
        self._t_s, self._vel = t_s, vel
        self._window.append((t_s, innovation))
        while self._window[0][0] < t_s - self.window_s:
            self._window.popleft()
        if self.jump_m == 0:
            return False
        size = float(np.linalg.norm(innovation))
        if size <= _AT_ONCE * self.jump_m:
            size = float(np.linalg.norm(np.mean([e for _, e in self._window], axis=0)))
        if size <= self.jump_m:
            return False
        self.epoch += 1
        self.jumped_at_s = t_s
        self.last_jump_m = size
        self._anchor(t_s, pos, vel)
        return True

    def _anchor(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> None:
        self._t_s = t_s
        self._ref = pos.copy()
        self._vel = vel
        self._window.clear()
