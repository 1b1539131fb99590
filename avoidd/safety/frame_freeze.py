"""Notice a frozen depth stream: a driver that keeps delivering the same image.

A real stereo camera never repeats a frame bit for bit (its noise changes the last digits of
nearly every pixel), but a hung driver or a stuck buffer does, and would keep the map showing
a world that has moved on. A cheap digest of a strided sample of each frame is compared with
the previous one; how long it has stayed the same is what `assess` compares with
safety.camera_frozen_s.

A frame with no depth anywhere in the sample (all sky, or a covered lens) looks the same every
time from a healthy camera too, so it is never taken as a repeat by content; a repeated
timestamp (the same exposure delivered again) still is.
"""

from __future__ import annotations

import hashlib

from avoidd.sensing.frame import DepthFrame

__all__ = ["FrameFreezeDetector", "frame_digest"]

# A prime stride shares no factor with any row width, so the sample walks across every column
# band instead of sampling the same few columns in each row. 640x480 -> ~44 k pixels, ~0.1 ms.
DEFAULT_STRIDE = 7


def frame_digest(frame: DepthFrame, stride: int = DEFAULT_STRIDE) -> bytes | None:
    """A 16-byte digest of every `stride`-th pixel and the shape; None if the sample is blank."""
    sample = frame.depth.reshape(-1)[::stride]
    if not sample.any():
        return None
    digest = hashlib.blake2b(sample.tobytes(), digest_size=16)
    digest.update(repr(frame.depth.shape).encode())
    return digest.digest()


class FrameFreezeDetector:
    """How long the frame content has been identical, on the caller's clock (`now`).

    The age counts from when the repeated content first arrived, so identical frames over
    0.3 s give 0.3 s; it keeps growing while no new frame comes, and a changed frame resets it.
    """

    def __init__(self, stride: int = DEFAULT_STRIDE) -> None:
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        self.stride = stride
        self.reset()

    def reset(self) -> None:
        """Forget the last frame (the source restarted)."""
        self._digest: bytes | None = None
        self._t_s: float | None = None
        self._content_since: float | None = None  # `now` the current content first arrived
        self._repeated = False

    def update(self, frame: DepthFrame, now: float) -> float:
        """Take the next frame; returns `frozen_s(now)`."""
        digest = frame_digest(frame, self.stride)
        same_content = digest is not None and digest == self._digest
        same_exposure = self._t_s is not None and frame.t_s == self._t_s
        if self._content_since is not None and (same_content or same_exposure):
            self._repeated = True
        else:
            self._content_since = now
            self._repeated = False
        self._digest = digest
        self._t_s = frame.t_s
        return self.frozen_s(now)

    @property
    def frozen_since_s(self) -> float | None:
        """When the repeating content first arrived; None while frames differ. A timestamp,
        not an age, so it can cross a process boundary without going stale."""
        return self._content_since if self._repeated else None

    def frozen_s(self, now: float) -> float:
        """Seconds the content has repeated as of `now`; 0 while frames differ."""
        since = self.frozen_since_s
        return 0.0 if since is None else max(0.0, now - since)
