"""One clock for the asyncio edges, optionally faster than real time.

Protocol and algorithm code never reads a clock: it is handed `now`. The asyncio tasks get
`now` and their sleeps from a Clock, so the demo can run the simulator and the daemon together
on one simulated time base running `scale` times faster than the wall.
"""

from __future__ import annotations

import asyncio
import time

# Times that are equal on a simulated clock's grid of steps can differ in the last bit: two
# times this close are the same time.
SAME_TIME_S = 1e-9


class Clock:
    def __init__(self, scale: float = 1.0, start_s: float | None = None) -> None:
        if not scale > 0:
            raise ValueError(f"time scale must be > 0, got {scale}")
        self.scale = scale
        self._wall0 = time.monotonic()
        self._start_s = self._wall0 if start_s is None else start_s

    def now(self) -> float:
        return self._start_s + (time.monotonic() - self._wall0) * self.scale

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(seconds, 0.0) / self.scale)
