"""The vehicle's own position estimate: truth plus GPS-like noise (an EKF stand-in).

A new noise sample is drawn at each GPS fix (GPS_RATE_HZ) and held until the next, which is
what a GPS-fed EKF looks like from outside: the reported position jumps by fix noise, the
controller flies on it, so the noise shows up as real wobble of the true track. A GPS glitch
(`glitch_ned`, set by the fault suite) shifts the estimate and not the vehicle, as an EKF
reset to a jumped GPS fix does. Like ArduPilot's position controller on such a reset
(AC_PosControl's EKF reset handling), the autopilot shifts its own targets by the same step
(`take_reset`), so the jump alone does not move the vehicle; a companion that goes on
streaming targets from the old frame does.
"""

from __future__ import annotations

import numpy as np

GPS_RATE_HZ = 10.0


class PositionEstimator:
    """Reported NED position and velocity; velocity is the truth (Doppler velocity is good)."""

    def __init__(self, noise_std_m: float, rng: np.random.Generator) -> None:
        self.noise_std_m = noise_std_m
        self._rng = rng
        self._noise = np.zeros(3)
        self._next_fix_s: float | None = None
        self.glitch_ned = np.zeros(3)  # a GPS jump: added to the estimate until set back
        self._applied_glitch = np.zeros(3)
        self._reset = np.zeros(3)
        self.pos_ned = np.zeros(3)
        self.vel_ned = np.zeros(3)

    def update(self, t_s: float, true_pos: np.ndarray, true_vel: np.ndarray) -> None:
        if self.noise_std_m > 0.0 and (self._next_fix_s is None or t_s >= self._next_fix_s):
            self._noise = self._rng.normal(0.0, self.noise_std_m, 3)
            self._next_fix_s = t_s + 1.0 / GPS_RATE_HZ
        self.pos_ned = true_pos + self._noise + self.glitch_ned
        self.vel_ned = true_vel.copy()
        if not np.array_equal(self.glitch_ned, self._applied_glitch):
            self._reset += self.glitch_ned - self._applied_glitch
            self._applied_glitch = self.glitch_ned.copy()

    def take_reset(self) -> np.ndarray | None:
        """The step the estimate jumped by since the last call (None: it did not)."""
        if not self._reset.any():
            return None
        step, self._reset = self._reset, np.zeros(3)
        return step
