"""The simulator camera's wire format: depth frames over a local stream socket.

One message per frame: a fixed little-endian header, then width * height uint16 depth values
(row-major, little-endian). `t_boot_us` is the simulator's time since boot, the same clock as
MAVLink's time_boot_ms, so the daemon places frames with the TIMESYNC mapping it already has
for poses, exactly as it must for any camera whose clock is not its own.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

MAGIC = b"AVDF"
# magic, seq, t_boot_us, width, height, fx, fy, cx, cy, depth_scale_m (metres per unit)
HEADER = struct.Struct("<4sIQHH5f")
MAX_PIXELS = 1280 * 800


class WireError(ValueError):
    """A header that cannot start a frame: the stream is out of step or not ours."""


@dataclass(frozen=True)
class FrameHeader:
    seq: int
    t_boot_us: int
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale_m: float

    @property
    def payload_bytes(self) -> int:
        return self.width * self.height * 2


def pack_frame(header: FrameHeader, depth: np.ndarray) -> bytes:
    if depth.dtype != np.uint16 or depth.shape != (header.height, header.width):
        raise ValueError(f"depth must be uint16 {header.height}x{header.width}, "
                         f"got {depth.dtype} {depth.shape}")
    head = HEADER.pack(MAGIC, header.seq & 0xFFFFFFFF, header.t_boot_us, header.width,
                       header.height, header.fx, header.fy, header.cx, header.cy,
                       header.depth_scale_m)
    return head + depth.astype("<u2", copy=False).tobytes()


def unpack_header(data: bytes) -> FrameHeader:
    if len(data) != HEADER.size:
        raise WireError(f"header is {len(data)} bytes, expected {HEADER.size}")
    magic, seq, t_us, w, h, fx, fy, cx, cy, scale = HEADER.unpack(data)
    if magic != MAGIC:
        raise WireError(f"bad magic {magic!r}")
    if not (w > 0 and h > 0 and w * h <= MAX_PIXELS):
        raise WireError(f"bad frame size {w}x{h}")
    return FrameHeader(seq, t_us, w, h, fx, fy, cx, cy, scale)


def unpack_depth(header: FrameHeader, payload: bytes) -> np.ndarray:
    if len(payload) != header.payload_bytes:
        raise WireError(f"payload is {len(payload)} bytes, expected {header.payload_bytes}")
    return np.frombuffer(payload, dtype="<u2").reshape(header.height, header.width).astype(
        np.uint16, copy=False)
