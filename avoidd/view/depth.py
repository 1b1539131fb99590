"""The depth image the live view shows: decimated, 8-bit, PNG. Made in the perception process,
where the frames are, so only a few kB a frame cross to the daemon, and only as often as
the view sends one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from avoidd.sensing.frame import DepthFrame


@dataclass(frozen=True)
class DepthPreview:
    """One frame for the view: PNG bytes of a `width` x `height` grey image."""

    t_s: float
    seq: int
    width: int
    height: int
    png: bytes


def preview_factor(width_px: int, max_width_px: int) -> int:
    """The smallest whole decimation that makes `width_px` at most `max_width_px` wide."""
    return max(1, math.ceil(width_px / max_width_px))


def grey_depth(depth: np.ndarray, depth_scale_m: float, max_range_m: float) -> np.ndarray:
    """uint8 image: 255 at 0 m falling to 1 at `max_range_m` and beyond; 0 = no return."""
    metres = depth.astype(np.float32) * depth_scale_m
    grey = 255.0 - 254.0 * np.clip(metres / max_range_m, 0.0, 1.0)
    return np.where(depth > 0, grey, 0.0).astype(np.uint8)


def depth_preview(frame: DepthFrame, max_width_px: int, max_range_m: float) -> DepthPreview:
    """Every n-th pixel of every n-th row (a nearest-pixel decimation: no averaging across an
    edge into depths nothing is at), greyed and PNG-compressed."""
    n = preview_factor(frame.intrinsics.width, max_width_px)
    grey = grey_depth(frame.depth[::n, ::n], frame.intrinsics.depth_scale_m, max_range_m)
    ok, png = cv2.imencode(".png", np.ascontiguousarray(grey))
    if not ok:
        raise ValueError("OpenCV could not encode the depth preview")
    return DepthPreview(frame.t_s, frame.seq, grey.shape[1], grey.shape[0], png.tobytes())
