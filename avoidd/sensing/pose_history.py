"""Recent vehicle poses, so each depth frame is placed with the pose at its own timestamp.

A frame is seen tens of milliseconds before it is processed; during a 90 deg/s yaw, using the
latest pose instead would smear the map by several degrees. Poses (world NED <- body FRD, on
our clock) come from the MAVLink side at 10-50 Hz and are interpolated: position linearly,
attitude by slerp. Written by the MAVLink loop and read by the perception worker, so access is
locked.
"""

from __future__ import annotations

import bisect
import math
import threading

import numpy as np

from avoidd.geometry import Pose
from avoidd.sensing.quaternion import quaternion_from_rotation, rotation_from_quaternion, slerp

__all__ = ["PoseHistory"]


class PoseHistory:
    def __init__(self, max_age_s: float = 5.0) -> None:
        if not max_age_s > 0:
            raise ValueError(f"max_age_s must be > 0, got {max_age_s}")
        self.max_age_s = max_age_s
        self._times: list[float] = []
        self._poses: list[tuple[np.ndarray, np.ndarray]] = []  # (position, quaternion)
        self._lock = threading.Lock()
        self.rejected = 0

    def __len__(self) -> int:
        return len(self._times)

    @property
    def newest_s(self) -> float | None:
        """Time of the newest pose: a frame newer than this must wait (or be dropped)."""
        with self._lock:
            return self._times[-1] if self._times else None

    def add(self, t_s: float, pose: Pose) -> bool:
        """Keep `pose` (world <- body) seen at `t_s`; a late sample is inserted in order.

        Returns False (and counts it in `rejected`) for a non-finite time or pose, or a sample
        older than the history keeps. A second sample at the same time replaces the first.
        """
        position = np.asarray(pose.translation, dtype=float)
        rotation = np.asarray(pose.rotation, dtype=float)
        if not (math.isfinite(t_s) and np.all(np.isfinite(position))
                and np.all(np.isfinite(rotation))):
            self.rejected += 1
            return False
        sample = (position.copy(), quaternion_from_rotation(rotation))
        with self._lock:
            if self._times and t_s < self._times[-1] - self.max_age_s:
                self.rejected += 1
                return False
            i = bisect.bisect_left(self._times, t_s)
            if i < len(self._times) and self._times[i] == t_s:
                self._poses[i] = sample
            else:
                self._times.insert(i, t_s)
                self._poses.insert(i, sample)
            self._prune()
        return True

    def at(self, t_s: float, tolerance_s: float = 0.05) -> Pose | None:
        """Pose (world <- body) at `t_s`, interpolated between the samples either side.

        None when t_s is outside the history, the samples either side are more than
        2 * tolerance_s apart, or the nearer one is more than tolerance_s away: the caller
        drops the frame rather than place it with a guessed pose.
        """
        if not math.isfinite(t_s):
            return None
        with self._lock:
            times = self._times
            if not times or t_s < times[0] or t_s > times[-1]:
                return None
            i = bisect.bisect_left(times, t_s)
            if times[i] == t_s:
                position, quaternion = self._poses[i]
                return Pose(rotation_from_quaternion(quaternion), position.copy())
            t0, t1 = times[i - 1], times[i]
            (p0, q0), (p1, q1) = self._poses[i - 1], self._poses[i]
        gap = t1 - t0
        if gap > 2 * tolerance_s or min(t_s - t0, t1 - t_s) > tolerance_s:
            return None
        fraction = (t_s - t0) / gap
        position = p0 + fraction * (p1 - p0)
        return Pose(rotation_from_quaternion(slerp(q0, q1, fraction)), position)

    def _prune(self) -> None:
        cutoff = self._times[-1] - self.max_age_s
        first = bisect.bisect_left(self._times, cutoff)
        if first:
            del self._times[:first]
            del self._poses[:first]
