"""A simulated Intel RealSense D435 depth stream, ray-cast from a World at the true pose.

The model keeps what matters to the obstacle map: the pinhole geometry, the depth range
(no data below the minimum Z of table 3.2 in the thesis, nor beyond `max_depth_m`), stereo
noise that grows with the square of the depth (Intel's RMS error formula), random dropouts,
and "flying pixels" half-way between a foreground edge and the background behind it, which
real stereo cameras produce and which a map must not turn into obstacles.

Pixel convention (OpenCV and librealsense): pixel (u, v), integers, has its centre on the
ray ((u - cx) / fx, (v - cy) / fy, 1) in the camera optical frame (x right, y down, z
forward). Depth is z (along the optical axis), not the range along the ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
import open3d as o3d

from avoidd.geometry import Pose
from avoidd.sim.world import World

D435_BASELINE_M = 0.050
D435_SUBPIXEL = 0.08
# Depth modes: (width, height) -> (fx = fy in pixels, minimum depth in metres).
# fx: 640x480 as the brief and a D435 give (about 80 deg across the 4:3 image); the 16:9 modes
# at 90 deg across (fx = width / 2, what D435 units report, within Intel's 87 +- 3 deg).
# Minimum depth: the thesis's table 3.2.
D435_MODES: dict[tuple[int, int], tuple[float, float]] = {
    (1280, 720): (640.0, 0.280),
    (848, 480): (424.0, 0.195),
    (640, 480): (382.0, 0.175),
    (640, 360): (320.0, 0.150),
}


class CameraModelError(ValueError):
    """A CameraModel field has a bad value; `field` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class CameraModel:
    """What the camera sees and how badly; defaults: a D435 depth stream at 640x480, 30 fps."""

    width: int = 640
    height: int = 480
    fx: float = 382.0
    fy: float = 382.0
    cx: float = 320.0
    cy: float = 240.0
    min_depth_m: float = 0.175
    max_depth_m: float = 10.0  # beyond: 0, "no data"; the D435 reports out to about 10 m
    depth_scale_m: float = 0.001  # metres per unit of the uint16 image: millimetres
    fps: float = 30.0
    noise: bool = True  # Gaussian depth noise, RMS = z^2 * subpixel / (fx * baseline)
    baseline_m: float = D435_BASELINE_M
    subpixel: float = D435_SUBPIXEL
    dropout_fraction: float = 0.01  # random pixels with no data
    flying_pixel_jump_m: float = 0.3  # a depth step larger than this is an edge
    flying_pixel_band_px: int = 2  # flying pixels reach this far into the background; 0: none
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise CameraModelError(f.name, f"must be finite, got {value!r}")
        for name in ("width", "height", "fx", "fy", "depth_scale_m", "fps", "baseline_m",
                     "max_depth_m"):
            if getattr(self, name) <= 0:
                raise CameraModelError(name, f"must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.min_depth_m < self.max_depth_m:
            raise CameraModelError("min_depth_m", f"must be in [0, max_depth_m), got "
                                                  f"{self.min_depth_m!r}")
        if self.max_depth_m / self.depth_scale_m > 65535:
            raise CameraModelError("max_depth_m", "does not fit uint16 at this depth_scale_m")
        if not 0.0 <= self.dropout_fraction < 1.0:
            raise CameraModelError("dropout_fraction", f"must be in [0, 1), got "
                                                       f"{self.dropout_fraction!r}")
        for name in ("subpixel", "flying_pixel_band_px"):
            if getattr(self, name) < 0:
                raise CameraModelError(name, f"must be >= 0, got {getattr(self, name)!r}")
        if self.flying_pixel_jump_m <= 0:
            raise CameraModelError("flying_pixel_jump_m",
                                   f"must be > 0, got {self.flying_pixel_jump_m!r}")

    @classmethod
    def d435(cls, width: int = 640, height: int = 480, **overrides: object) -> CameraModel:
        """A D435 depth mode of table 3.2 (1280x720, 848x480, 640x480, 640x360)."""
        if (width, height) not in D435_MODES:
            modes = ", ".join(f"{w}x{h}" for w, h in D435_MODES)
            raise CameraModelError("resolution", f"{width}x{height} is not a D435 depth mode "
                                                 f"({modes})")
        f, min_depth = D435_MODES[(width, height)]
        params: dict = dict(width=width, height=height, fx=f, fy=f, cx=width / 2.0,
                            cy=height / 2.0, min_depth_m=min_depth)
        params.update(overrides)
        return cls(**params)

    def without_noise(self) -> CameraModel:
        """The same camera with perfect depth: no noise, dropouts or flying pixels."""
        return replace(self, noise=False, dropout_fraction=0.0, flying_pixel_band_px=0)

    def intrinsic_matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def depth_rms_m(self, z_m: np.ndarray | float) -> np.ndarray | float:
        """Intel's stereo RMS depth error at depth z: z^2 * subpixel / (focal_px * baseline)."""
        return np.square(z_m) * (self.subpixel / (self.fx * self.baseline_m))

    @property
    def horizontal_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    def rng(self) -> np.random.Generator:
        """A fresh random stream for one camera's noise, from `seed`."""
        return np.random.default_rng(self.seed)


Scene = o3d.t.geometry.RaycastingScene


def true_depth_m(model: CameraModel, scene_or_world: Scene | World, t_s: float,
                 camera_pose_world: Pose) -> np.ndarray:
    """(height, width) float32 z-depth in metres of the first surface; inf where none."""
    scene = scene_or_world.scene_at(t_s) if isinstance(scene_or_world, World) else scene_or_world
    world_to_camera = camera_pose_world.inverse()
    extrinsic = np.eye(4)
    extrinsic[:3, :3] = world_to_camera.rotation
    extrinsic[:3, 3] = world_to_camera.translation
    # open3d casts pixel (u, v) through (u + 0.5, v + 0.5): shift the principal point so the
    # ray of pixel u passes through (u - cx) / fx as the wire format's consumers assume.
    k = model.intrinsic_matrix()
    k[0, 2] += 0.5
    k[1, 2] += 0.5
    rays = Scene.create_rays_pinhole(o3d.core.Tensor(k), o3d.core.Tensor(extrinsic),
                                     model.width, model.height)
    # Ray directions have z = 1 in the camera frame, so the hit distance is the z-depth.
    return scene.cast_rays(rays)["t_hit"].numpy()


def render_clean(model: CameraModel, scene_or_world: Scene | World, t_s: float,
                 camera_pose_world: Pose) -> np.ndarray:
    """uint16 depth image (units of depth_scale_m, 0 = no data) with no noise of any kind."""
    return _encode(model, true_depth_m(model, scene_or_world, t_s, camera_pose_world))


def render(model: CameraModel, scene_or_world: Scene | World, t_s: float,
           camera_pose_world: Pose, rng: np.random.Generator) -> np.ndarray:
    """uint16 depth image as the camera would deliver it, rendered at the TRUE pose."""
    z = true_depth_m(model, scene_or_world, t_s, camera_pose_world)
    if model.flying_pixel_band_px > 0:
        z = add_flying_pixels(z, model.flying_pixel_jump_m, model.flying_pixel_band_px, rng)
    if model.noise:
        with np.errstate(invalid="ignore", over="ignore"):  # no-hit pixels stay non-finite
            z = z + rng.standard_normal(z.shape, dtype=np.float32) * (
                np.square(z) * np.float32(model.subpixel / (model.fx * model.baseline_m)))
    image = _encode(model, z)
    if model.dropout_fraction > 0.0:
        count = rng.binomial(image.size, model.dropout_fraction)
        image.reshape(-1)[rng.integers(0, image.size, count)] = 0
    return image


def add_flying_pixels(z: np.ndarray, jump_m: float, band_px: int,
                      rng: np.random.Generator) -> np.ndarray:
    """Where neighbours differ by more than `jump_m`, the background pixels next to the edge
    (1 to `band_px` of them, horizontally and vertically) take a depth between the two sides,
    as a stereo matcher's window straddling the edge gives. No-hit pixels are left alone."""
    out = z.copy()
    zf = np.where(np.isfinite(z), z, np.float32(np.nan))  # NaN fails every comparison
    for axis in (0, 1):
        step = np.diff(zf, axis=axis)
        edge = np.nonzero(np.abs(step) > jump_m)  # between i and i + 1 along `axis`
        rising = step[edge] > 0.0
        for sign, side in ((1, rising), (-1, ~rising)):
            _fly(zf, out, axis, (edge[0][side], edge[1][side]), sign, jump_m, band_px, rng)
    return out


def _fly(zf: np.ndarray, out: np.ndarray, axis: int, edge: tuple[np.ndarray, np.ndarray],
         sign: int, jump_m: float, band_px: int, rng: np.random.Generator) -> None:
    """One direction: the background lies at +sign along `axis` from the foreground."""
    along, across = edge[axis], edge[1 - axis]
    length = zf.shape[axis]

    def at(pos: np.ndarray, other: np.ndarray = across) -> tuple[np.ndarray, np.ndarray]:
        return (pos, other) if axis == 0 else (other, pos)

    near_pos = along if sign > 0 else along + 1
    far_pos = along + 1 if sign > 0 else along
    near, far = zf[at(near_pos)], zf[at(far_pos)]
    keep = np.ones(len(along), dtype=bool)
    for k in range(band_px):
        pos = far_pos + sign * k
        keep &= (pos >= 0) & (pos < length)
        pos = np.clip(pos, 0, length - 1)
        target = zf[at(pos)]
        keep &= np.abs(target - far) < jump_m  # still on the background surface
        if k > 0:
            keep &= rng.random(len(keep)) < 0.5  # so the band is 1..band_px wide
        u = rng.random(int(keep.sum()), dtype=np.float32)
        out[at(pos[keep], across[keep])] = near[keep] + u * (target[keep] - near[keep])


def _encode(model: CameraModel, z: np.ndarray) -> np.ndarray:
    """Metres to uint16 units; out of range and no-hit (inf, NaN) become 0, "no data"."""
    with np.errstate(invalid="ignore"):
        valid = (z >= model.min_depth_m) & (z <= model.max_depth_m)
    units = np.rint(np.where(valid, z, 0.0) * np.float32(1.0 / model.depth_scale_m))
    return units.astype(np.uint16)
