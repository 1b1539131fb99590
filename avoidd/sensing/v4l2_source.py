"""A RealSense D4xx depth node read through OpenCV's V4L2 backend, with no librealsense.

The D4xx exposes its depth stream as a UVC node (one of several /dev/video* per camera) in the
Z16 format: little-endian uint16 depth units per pixel. We ask OpenCV for raw frames
(CAP_PROP_CONVERT_RGB = 0); depending on the OpenCV build they come back as a (1, N) uint8
buffer, an (H, W, 2) uint8 array or an (H, W) uint16 array, and `decode_z16` accepts each.
Device numbers change across replugs: configure a /dev/v4l/by-id/... path rather than
/dev/videoN.

The V4L2 node carries no calibration, so the intrinsics and the depth scale come from the
configuration. Read them off the camera once with `rs-enumerate-devices -c` (librealsense's
tool, on any machine): for the "Depth" stream at your <width>x<height> Z16 it prints Width,
Height, PPX, PPY, Fx and Fy, which are our width, height, cx, cy, fx and fy. The depth scale
is the depth sensor's "Depth Units" option (0.001 m on a D4xx unless someone changed it).
Take the values of the exact resolution you stream: they differ per resolution.

Timestamps are our clock when the frame arrived minus `latency_s` (exposure to arrival, a few
tens of ms on a D4xx over USB 3); the pose is looked up at that time.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any, Protocol

import cv2
import numpy as np

from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics
from avoidd.sensing.source import Backoff, Clock, ReconnectingSource, Sleep, SourceUnavailable

__all__ = ["V4l2DepthSource", "decode_z16", "open_v4l2_capture"]

Z16 = cv2.VideoWriter_fourcc(*"Z16 ")


class Capture(Protocol):
    """The part of cv2.VideoCapture we use, so tests can inject a fake."""

    def isOpened(self) -> bool: ...  # noqa: N802 - OpenCV's name

    def set(self, prop: int, value: float) -> bool: ...

    def get(self, prop: int) -> float: ...

    def read(self) -> tuple[bool, Any]: ...

    def release(self) -> None: ...


def open_v4l2_capture(device: str | int) -> Capture:
    return cv2.VideoCapture(device, cv2.CAP_V4L2)


def decode_z16(raw: Any, width: int, height: int) -> np.ndarray:
    """Raw Z16 from OpenCV in any of its shapes -> (height, width) uint16, C-contiguous.

    Raises FrameError when the buffer does not hold exactly width * height 16-bit pixels.
    """
    if not isinstance(raw, np.ndarray):
        raise FrameError(f"Z16 frame is {type(raw).__name__}, not an array")
    expected = width * height * 2
    if raw.dtype not in (np.uint8, np.uint16) or raw.nbytes != expected:
        raise FrameError(f"Z16 frame of {width}x{height} needs {expected} bytes, got "
                         f"{raw.nbytes} ({raw.dtype} {raw.shape})")
    if raw.dtype == np.uint16:
        return np.ascontiguousarray(raw).reshape(height, width)
    # Bytes: Z16 is little-endian whatever the host; .view() reinterprets without copying.
    return np.ascontiguousarray(raw).reshape(-1).view("<u2").reshape(height, width).astype(
        np.uint16, copy=False)


class _Mismatch(SourceUnavailable):
    """The device is there but will not give Z16 at the configured size."""


class V4l2DepthSource(ReconnectingSource):
    """Blocking Z16 reader that reopens the device, with backoff, whenever a read fails."""

    def __init__(self, device: str | int, intrinsics: Intrinsics, fps: int,
                 latency_s: float, *, buffer_count: int | None = None,
                 capture_factory: Callable[[str | int], Capture] = open_v4l2_capture,
                 clock: Clock = time.monotonic, sleep: Sleep = time.sleep,
                 backoff: Backoff | None = None) -> None:
        super().__init__(clock=clock, sleep=sleep, backoff=backoff)
        self.name = f"depth camera {device}"
        self.device = device
        self.intrinsics = intrinsics
        self.fps = fps
        self.latency_s = latency_s
        self.buffer_count = buffer_count
        self._factory = capture_factory
        self._cap: Capture | None = None
        self._seq = 0

    def open(self) -> None:
        """Check the configuration and try the device once; a missing device is retried later.

        Raises FrameError for bad intrinsics, fps or latency, or for a device that is present
        but will not stream Z16 at the configured size (the colour or IR node, a wrong size).
        """
        self.intrinsics.validate()
        if isinstance(self.fps, bool) or not isinstance(self.fps, int) or self.fps <= 0:
            raise FrameError(f"fps must be a positive integer, got {self.fps!r}")
        if not self.latency_s >= 0:
            raise FrameError(f"latency_s must be >= 0, got {self.latency_s!r}")
        try:
            self._connect()
        except _Mismatch as err:
            raise FrameError(f"{self.device}: {err}") from err
        except SourceUnavailable as err:
            self._unavailable(err)
        else:
            self._ever_connected = True

    def _connected(self) -> bool:
        return self._cap is not None

    def _connect(self) -> None:
        try:
            cap = self._factory(self.device)
        except (cv2.error, OSError) as err:
            raise SourceUnavailable(f"cannot open: {err}") from err
        try:
            self._configure(cap)
        except SourceUnavailable:
            cap.release()
            raise
        self._cap = cap

    def _configure(self, cap: Capture) -> None:
        if not cap.isOpened():
            raise SourceUnavailable("cannot open (unplugged, busy, or no such device)")
        # OpenCV's V4L2 backend wants the format first, then the size.
        cap.set(cv2.CAP_PROP_FOURCC, Z16)
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.intrinsics.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.intrinsics.height)
        cap.set(cv2.CAP_PROP_FPS, self.fps)
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        if self.buffer_count is not None:
            cap.set(cv2.CAP_PROP_BUFFERSIZE, self.buffer_count)
        got = (int(cap.get(cv2.CAP_PROP_FOURCC)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
               int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        want = (Z16, self.intrinsics.width, self.intrinsics.height)
        if got != want:
            raise _Mismatch(f"wanted Z16 {want[1]}x{want[2]}, the device gives "
                            f"{_fourcc_name(got[0])!r} {got[1]}x{got[2]} (is it the depth node?)")

    def _disconnect(self) -> None:
        if self._cap is not None:
            cap, self._cap = self._cap, None
            with contextlib.suppress(cv2.error):
                cap.release()

    def _read_frame(self, deadline: float) -> DepthFrame | None:
        assert self._cap is not None
        try:
            ok, raw = self._cap.read()
        except cv2.error:
            ok, raw = False, None
        arrived = self._clock()
        if not ok or raw is None:
            self._lost("read failed")
            return None
        try:
            depth = decode_z16(raw, self.intrinsics.width, self.intrinsics.height)
            frame = DepthFrame.checked(depth, self.intrinsics, arrived - self.latency_s,
                                       self._seq)
        except FrameError:
            self.stats.errors += 1
            self.stats.dropped += 1
            return None
        self._seq += 1
        return frame


def _fourcc_name(code: int) -> str:
    return "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4))
