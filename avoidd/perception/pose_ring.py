"""Vehicle poses from the MAVLink process to the perception process, never blocking either.

A fixed ring of slots in shared memory: the writer fills a slot and then bumps a counter; the
reader takes every slot written since it last looked. No lock and no queue, so a stalled
perception process can never back-pressure the MAVLink loop; a reader that falls a whole ring
behind loses the oldest poses and counts them.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass

import numpy as np

FIELDS = 8  # t_s (our clock), north, east, down (m), roll, pitch, yaw (rad), epoch
DEFAULT_SLOTS = 512  # ~17 s of poses at 30 Hz


@dataclass(frozen=True)
class PoseSample:
    t_s: float
    position_ned: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    epoch: int = 0  # one more after each jump of the estimate (avoidd.safety.pose_jump)


class PoseRing:
    """Create in the parent, pass to the child process (it pickles as shared memory)."""

    def __init__(self, slots: int = DEFAULT_SLOTS, ctx=None) -> None:
        ctx = ctx or mp.get_context("spawn")
        self.slots = slots
        self._buf = ctx.RawArray("d", slots * FIELDS)
        self._count = ctx.RawValue("q", 0)
        self._offset = ctx.RawValue("d", float("nan"))
        self._read = 0
        self.lost = 0

    def __getstate__(self) -> dict:
        return {"slots": self.slots, "_buf": self._buf, "_count": self._count,
                "_offset": self._offset}

    @property
    def autopilot_offset_s(self) -> float | None:
        """Our clock minus the autopilot's boot clock (TIMESYNC), for cameras stamped in
        autopilot time such as the simulator's; None until the MAVLink side knows it."""
        value = self._offset.value
        return None if value != value else value

    @autopilot_offset_s.setter
    def autopilot_offset_s(self, value: float | None) -> None:
        self._offset.value = float("nan") if value is None else value

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._read = 0
        self.lost = 0

    def _array(self) -> np.ndarray:
        return np.frombuffer(self._buf, dtype=np.float64).reshape(self.slots, FIELDS)

    def write(self, sample: PoseSample) -> None:
        n = self._count.value
        self._array()[n % self.slots] = (sample.t_s, *sample.position_ned, sample.roll_rad,
                                         sample.pitch_rad, sample.yaw_rad, sample.epoch)
        self._count.value = n + 1

    def read_new(self) -> list[PoseSample]:
        """Every sample written since the last call, oldest first."""
        end = self._count.value
        safe = self.slots - 1  # the writer may be filling the slot after `end` right now
        start = max(self._read, end - safe)
        rows = self._array()[[i % self.slots for i in range(start, end)]].copy()
        overwritten = self._count.value - safe - start  # slots reused while we copied
        if overwritten > 0:
            rows = rows[overwritten:]
            start += overwritten
        self.lost += start - self._read
        self._read = end
        return [PoseSample(r[0], (r[1], r[2], r[3]), r[4], r[5], r[6], int(r[7]))
                for r in rows]
