"""Client of the simulator's depth camera: frames over a UNIX stream socket (see wire.py).

The simulator stamps frames with its boot clock (t_boot_us, MAVLink's time base), so frames
are placed on our clock with the TIMESYNC mapping the MAVLink side keeps, handed in as
`to_local(t_boot_us) -> seconds | None`. Without a mapping yet, a frame is stamped with its
arrival time and counted in `stats.unsynced`: usable for a stationary vehicle, approximate in
motion. The client reconnects whenever the simulator restarts, and realigns on the next
header when the byte stream is out of step.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics
from avoidd.sensing.source import Backoff, Clock, ReconnectingSource, Sleep, SourceUnavailable
from avoidd.sensing.wire import HEADER, MAGIC, MAX_PIXELS, WireError, unpack_depth, unpack_header

__all__ = ["SimDepthSource", "boot_us_mapper"]

ToLocal = Callable[[int], "float | None"]

_RECV_BYTES = 1 << 20
# Give up realigning and reconnect after skipping this much: a few of the largest frames.
MAX_SKIP_BYTES = 3 * (HEADER.size + 2 * MAX_PIXELS)


def _from_float32(value: float) -> float:
    """The shortest decimal that a wire float32 stands for: 0.001, not 0.0010000000474974513."""
    return float(str(np.float32(value)))


def boot_us_mapper(timesync: Any) -> ToLocal:
    """`to_local` for a TimeSync, whose own `to_local` takes milliseconds, not microseconds."""
    return lambda t_boot_us: timesync.to_local(t_boot_us / 1000.0)


class SimDepthSource(ReconnectingSource):
    """Blocking reader of the simulator's camera socket, surviving simulator restarts."""

    def __init__(self, path: str | Path, to_local: ToLocal | None = None, *,
                 clock: Clock = time.monotonic, sleep: Sleep = time.sleep,
                 backoff: Backoff | None = None, max_skip_bytes: int = MAX_SKIP_BYTES) -> None:
        super().__init__(clock=clock, sleep=sleep, backoff=backoff)
        self.path = str(path)
        self.max_skip_bytes = max_skip_bytes
        self.name = f"sim camera {self.path}"
        self.to_local = to_local
        self._sock: socket.socket | None = None
        self._buf = bytearray()
        self._skipped = 0  # bytes skipped since the stream was last in step
        self._last_seq: int | None = None

    def open(self) -> None:
        """Try the socket once; a simulator that is not up yet is retried by `read`."""
        if not self.path:
            raise FrameError("sim camera socket path is empty")
        self._try_connect()

    def _connected(self) -> bool:
        return self._sock is not None

    def _connect(self) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(self.path)
        except OSError as err:
            sock.close()
            raise SourceUnavailable(f"cannot connect: {err}") from err
        self._sock = sock
        self._buf.clear()
        self._skipped = 0
        self._last_seq = None

    def _disconnect(self) -> None:
        if self._sock is not None:
            sock, self._sock = self._sock, None
            sock.close()

    def _read_frame(self, deadline: float) -> DepthFrame | None:
        while self._sock is not None:
            frame, complete = self._parse()
            if frame is not None:
                return frame
            if self._sock is None:
                return None
            if complete:
                continue  # bytes were consumed without a frame: look at what follows
            remaining = deadline - self._clock()
            if remaining <= 0 or not self._receive(remaining):
                return None
        return None

    def _receive(self, timeout_s: float) -> bool:
        """Append what the socket has within `timeout_s`; False on timeout or loss."""
        assert self._sock is not None
        try:
            self._sock.settimeout(timeout_s)
            data = self._sock.recv(_RECV_BYTES)
        except TimeoutError:
            return False
        except OSError as err:
            self._lost(f"socket error: {err}")
            return False
        if not data:
            self._lost("simulator closed the connection")
            return False
        self._buf += data
        return True

    def _parse(self) -> tuple[DepthFrame | None, bool]:
        """(frame, consumed): a frame if one is complete in the buffer; consumed is True when
        bytes were used up (a frame, a dropped frame or skipped garbage)."""
        if len(self._buf) < HEADER.size:
            return None, False
        try:
            header = unpack_header(bytes(self._buf[:HEADER.size]))
        except WireError:
            return None, self._resync()
        end = HEADER.size + header.payload_bytes
        if len(self._buf) < end:
            return None, False
        payload = bytes(self._buf[HEADER.size:end])
        del self._buf[:end]
        self._skipped = 0
        arrived = self._clock()
        self._count_gap(header.seq)
        try:
            intrinsics = Intrinsics(header.width, header.height, *map(
                _from_float32, (header.fx, header.fy, header.cx, header.cy,
                                header.depth_scale_m)))
            depth = unpack_depth(header, payload)
            frame = DepthFrame.checked(depth, intrinsics, self._stamp(header.t_boot_us, arrived),
                                       header.seq)
        except (FrameError, WireError):
            self.stats.errors += 1
            self.stats.dropped += 1
            return None, True
        return frame, True

    def _resync(self) -> bool:
        """Skip to the next MAGIC; reconnect if none turns up within a few frames' bytes."""
        if self._skipped == 0:
            self.stats.resyncs += 1
            self.stats.errors += 1
        start = self._buf.find(MAGIC, 1)
        # Without a MAGIC, keep the last bytes: they may be the start of one.
        skip = len(self._buf) - (len(MAGIC) - 1) if start < 0 else start
        del self._buf[:skip]
        self._skipped += skip
        if self._skipped > self.max_skip_bytes:
            self._lost(f"no frame header in {self._skipped} bytes")
            return False
        return start >= 0

    def _count_gap(self, seq: int) -> None:
        if self._last_seq is not None and seq > self._last_seq + 1:
            self.stats.dropped += seq - self._last_seq - 1
        self._last_seq = seq

    def _stamp(self, t_boot_us: int, arrived: float) -> float:
        local: float | None = None
        if self.to_local is not None:
            try:
                local = self.to_local(t_boot_us)
            except Exception:  # a mapping that fails must not stop the camera
                local = None
        if local is None or not math.isfinite(local):
            self.stats.unsynced += 1
            return arrived
        return float(local)
