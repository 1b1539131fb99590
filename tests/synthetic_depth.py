"""A synthetic noisy depth frame of a few planes, with the truth to score filters against.

The noise imitates a stereo depth camera: Gaussian with sigma proportional to z^2 (stereo
disparity error), 1 % dropouts, and flying pixels (depths between the two sides) along depth
edges. Used by the filter tests and the perception benchmark; seeded, so it is repeatable.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from avoidd.sensing.frame import Intrinsics

__all__ = ["Rect", "default_scene", "distance_to_scene", "noisy_depth", "render_depth",
           "spurious_fraction", "D435_640"]

# A RealSense D435 depth stream at 640x480 (typical factory calibration).
D435_640 = Intrinsics(640, 480, 385.0, 385.0, 320.0, 240.0, 0.001)


@dataclass(frozen=True)
class Rect:
    """A finite plane in the camera optical frame: centre, two unit in-plane axes, half sizes."""

    centre: tuple[float, float, float]
    axis_u: tuple[float, float, float]
    axis_v: tuple[float, float, float]
    half_u: float
    half_v: float


def default_scene() -> list[Rect]:
    """A wall 4.5 m ahead, the floor 1 m below the camera, a box face at 2 m on the left and
    a panel turned 45 deg at 3 m on the right: fronto-parallel, grazing and oblique surfaces
    and four depth edges."""
    s = 2 ** -0.5
    return [
        Rect((0.0, 0.0, 4.5), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 8.0, 6.0),
        Rect((0.0, 1.0, 2.25), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 8.0, 2.25),
        Rect((-0.7, 0.2, 2.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.5, 0.8),
        Rect((1.0, -0.1, 3.0), (s, 0.0, -s), (0.0, 1.0, 0.0), 0.5, 0.6),
    ]


def render_depth(scene: list[Rect], intrinsics: Intrinsics) -> np.ndarray:
    """Exact z (metres, float64) of the nearest surface per pixel; 0 where nothing is hit."""
    u = (np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy
    rays = np.stack(np.broadcast_arrays(u[None, :], v[:, None], 1.0), axis=-1)  # z = 1
    best = np.full(rays.shape[:2], np.inf)
    for rect in scene:
        c, a, b = (np.asarray(x, dtype=float) for x in (rect.centre, rect.axis_u, rect.axis_v))
        n = np.cross(a, b)
        denom = rays @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (c @ n) / denom
            hit = rays * z[..., None] - c
        ok = (z > 0) & (np.abs(hit @ a) <= rect.half_u) & (np.abs(hit @ b) <= rect.half_v)
        best = np.where(ok & (z < best), z, best)
    return np.where(np.isfinite(best), best, 0.0)


def noisy_depth(intrinsics: Intrinsics = D435_640, scene: list[Rect] | None = None, *,
                seed: int = 0, sigma_per_m2: float = 0.005, dropout: float = 0.01,
                flying: float = 0.5) -> np.ndarray:
    """uint16 depth of `scene` with stereo-like noise, dropouts and flying pixels."""
    rng = np.random.default_rng(seed)
    z = render_depth(scene if scene is not None else default_scene(), intrinsics)
    noisy = z + rng.normal(size=z.shape) * sigma_per_m2 * z * z
    # Flying pixels: within a pixel of a depth edge, a random mix of the two sides.
    zf = z.astype(np.float32)
    high = cv2.dilate(zf, np.ones((3, 3), np.uint8))
    low = cv2.erode(np.where(zf > 0, zf, np.float32(1e9)).astype(np.float32),
                    np.ones((3, 3), np.uint8))
    edge = (z > 0) & (high - low > 0.3)
    fly = edge & (rng.random(z.shape) < flying)
    mix = rng.uniform(0.1, 0.9, size=z.shape)
    noisy = np.where(fly, low + mix * (high - low), noisy)
    noisy[rng.random(z.shape) < dropout] = 0.0
    noisy[z == 0] = 0.0
    units = np.round(noisy / intrinsics.depth_scale_m)
    return np.clip(units, 0, np.iinfo(np.uint16).max).astype(np.uint16)


def distance_to_scene(points_cam: np.ndarray, scene: list[Rect]) -> np.ndarray:
    """Distance (m) from each camera-frame point to the nearest rectangle of the scene."""
    best = np.full(len(points_cam), np.inf)
    for rect in scene:
        c, a, b = (np.asarray(x, dtype=float) for x in (rect.centre, rect.axis_u, rect.axis_v))
        rel = points_cam - c
        du = np.clip(rel @ a, -rect.half_u, rect.half_u)
        dv = np.clip(rel @ b, -rect.half_v, rect.half_v)
        nearest = c + du[:, None] * a + dv[:, None] * b
        best = np.minimum(best, np.linalg.norm(points_cam - nearest, axis=1))
    return best


def spurious_fraction(points_cam: np.ndarray, scene: list[Rect], tolerance_m: float = 0.3
                      ) -> float:
    """Share of points further than `tolerance_m` from every true surface (0 for no points)."""
    if len(points_cam) == 0:
        return 0.0
    return float(np.mean(distance_to_scene(points_cam, scene) > tolerance_m))
