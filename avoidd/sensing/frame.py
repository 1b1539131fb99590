"""A depth frame and the pinhole intrinsics it is read with, checked once where it enters.

Every source builds frames with `DepthFrame.checked`, so the filters can trust dtype, shape and
timestamp without re-checking them each frame. Depth is in device units (uint16, 0 = no
return); `Intrinsics.depth_scale_m` turns units into metres along the optical axis (z).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from avoidd.errors import AvoiddError

__all__ = ["MIN_SIDE_PX", "DepthFrame", "FrameError", "Intrinsics"]

# The smallest image side the filters handle: decimation by 4 still leaves 4 pixels, and
# OpenCV never takes the image for a scalar (it does with a 1x1 or 4x1 array).
MIN_SIDE_PX = 16


class FrameError(AvoiddError):
    """A depth frame or its intrinsics cannot be used: wrong size, type, or parameters."""


def _finite(value: Any) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value))


def _finite_positive(value: Any) -> bool:
    return _finite(value) and value > 0


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole model of the depth image: pixels (u right, v down) <-> camera optical frame."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale_m: float  # metres per depth unit (RealSense Z16: 0.001)

    def validate(self) -> Intrinsics:
        """Raise FrameError naming the first unusable field; returns self for chaining."""
        for name in ("width", "height"):
            value = getattr(self, name)
            if (not isinstance(value, numbers.Integral) or isinstance(value, bool)
                    or value < MIN_SIDE_PX):
                raise FrameError(f"intrinsics.{name} must be an integer >= {MIN_SIDE_PX}, "
                                 f"got {value!r}")
        for name in ("fx", "fy", "depth_scale_m"):
            if not _finite_positive(getattr(self, name)):
                raise FrameError(f"intrinsics.{name} must be finite and > 0, "
                                 f"got {getattr(self, name)!r}")
        for name, size in (("cx", self.width), ("cy", self.height)):
            value = getattr(self, name)
            if not (_finite(value) and 0.0 <= value <= size):
                raise FrameError(f"intrinsics.{name} must lie inside the image [0, {size}], "
                                 f"got {value!r}")
        return self

    def decimated(self, factor: int) -> Intrinsics:
        """Intrinsics of the image whose pixel (u', v') is the block [f*u', f*u' + f) of this one
        (a remainder narrower than a block is cropped).

        The block's centre is at f*u' + (f - 1)/2, hence the shifted principal point.
        """
        if factor == 1:
            return self
        offset = (factor - 1) / 2.0
        return Intrinsics(width=self.width // factor, height=self.height // factor,
                          fx=self.fx / factor, fy=self.fy / factor,
                          cx=(self.cx - offset) / factor, cy=(self.cy - offset) / factor,
                          depth_scale_m=self.depth_scale_m)

    def as_dict(self) -> dict[str, Any]:
        """Plain Python numbers, ready for JSON."""
        return {k: (int(v) if k in ("width", "height") else float(v))
                for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Intrinsics:
        """Build and validate from a mapping (a recording line, a config section)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise FrameError(f"intrinsics: unknown key(s) {', '.join(unknown)}")
        try:
            return cls(**data).validate()
        except TypeError as err:
            raise FrameError(f"intrinsics: {err}") from err


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image, stamped on our clock (seconds) when the scene was seen."""

    depth: np.ndarray
    intrinsics: Intrinsics
    t_s: float
    seq: int

    @classmethod
    def checked(cls, depth: np.ndarray, intrinsics: Intrinsics, t_s: float,
                seq: int) -> DepthFrame:
        """Build a frame, raising FrameError for anything the filters could not trust."""
        problem = cls(depth, intrinsics, t_s, seq).problem()
        if problem is not None:
            raise FrameError(problem)
        return cls(depth, intrinsics, float(t_s), int(seq))

    def problem(self) -> str | None:
        """What makes this frame unusable, or None. Cheap (no pixel is read), so a consumer
        handed a frame built without `checked` can drop it instead of crashing in OpenCV."""
        depth, intrinsics, t_s, seq = self.depth, self.intrinsics, self.t_s, self.seq
        if not isinstance(intrinsics, Intrinsics):
            return f"intrinsics must be Intrinsics, got {type(intrinsics).__name__}"
        try:
            intrinsics.validate()
        except FrameError as err:
            return str(err)
        if not isinstance(depth, np.ndarray):
            return f"depth must be a numpy array, got {type(depth).__name__}"
        if depth.ndim != 2:
            return f"depth must be 2-D (H, W), got shape {depth.shape}"
        if depth.dtype != np.uint16:
            return f"depth must be uint16, got {depth.dtype}"
        expected = (intrinsics.height, intrinsics.width)
        if depth.shape != expected:
            return (f"depth is {depth.shape[0]}x{depth.shape[1]} (HxW) but the intrinsics say "
                    f"{expected[0]}x{expected[1]}")
        if not depth.flags.c_contiguous:
            return "depth must be C-contiguous"
        if not _finite(t_s):
            return f"t_s must be a finite number of seconds, got {t_s!r}"
        if not isinstance(seq, numbers.Integral) or isinstance(seq, bool) or seq < 0:
            return f"seq must be a non-negative integer, got {seq!r}"
        return None
