"""The simulated D435: frame conventions, depth range, noise, dropouts and flying pixels."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avoidd.geometry import Pose, camera_mount
from avoidd.sim.depth_camera import (
    CameraModel,
    CameraModelError,
    add_flying_pixels,
    render,
    render_clean,
    true_depth_m,
)
from avoidd.sim.world import World, load_world

HOME = "home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}\n"
MODEL = CameraModel()
CLEAN = MODEL.without_noise()


def _world(tmp_path: Path, obstacles: str, floor: bool = False) -> World:
    path = tmp_path / "w.yaml"
    path.write_text(HOME + f"floor: {str(floor).lower()}\nobstacles:\n{obstacles}")
    return load_world(path)


def _wall_north(tmp_path: Path, distance_m: float) -> World:
    return _world(tmp_path, f"  - {{type: box, center_ned: [{distance_m + 0.5}, 0, 0], "
                            "size_m: [1, 40, 40]}\n")


def _camera(mount: Pose | None = None, position=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> Pose:
    body = Pose.from_euler(position, 0.0, 0.0, yaw_rad)
    return body.compose(mount or camera_mount((0.0, 0.0, 0.0)))


def test_wall_three_metres_ahead_is_3000_mm_everywhere(tmp_path: Path) -> None:
    image = render_clean(MODEL, _wall_north(tmp_path, 3.0), 0.0, _camera())
    assert image.shape == (480, 640) and image.dtype == np.uint16
    for v, u in ((240, 320), (0, 0), (0, 639), (479, 0), (479, 639)):
        assert abs(int(image[v, u]) - 3000) <= 1, (v, u, image[v, u])
    assert np.abs(image.astype(int) - 3000).max() <= 1


def test_pixel_centres_follow_the_opencv_convention(tmp_path: Path) -> None:
    # An edge 10.25 px right of the principal point at 3 m: column 330 (10 px) misses it,
    # column 331 hits. A half-pixel shift in the ray grid would flip column 330.
    edge_east = 3.0 * 10.25 / MODEL.fx
    world = _world(tmp_path, f"  - {{type: box, center_ned: [3.005, {edge_east + 10}, 0], "
                             "size_m: [0.01, 20, 40]}\n")  # thin: no side face in view
    row = render_clean(MODEL, world, 0.0, _camera())[240]
    assert row[330] == 0 and row[331] == 3000


def test_mount_yaw_90_sees_the_east_wall(tmp_path: Path) -> None:
    world = _world(tmp_path, "  - {type: box, center_ned: [0, 3.5, 0], size_m: [40, 1, 40]}\n")
    east = render_clean(MODEL, world, 0.0, _camera(camera_mount((0, 0, 0), yaw_deg=90)))
    assert abs(int(east[240, 320]) - 3000) <= 1 and abs(int(east[0, 0]) - 3000) <= 1
    assert render_clean(MODEL, world, 0.0, _camera())[240, 320] == 0  # looking north: nothing
    # the same through the vehicle's own yaw, with the camera 0.1 m forward of its centre
    turned = render_clean(MODEL, world, 0.0,
                          _camera(camera_mount((0.1, 0, 0)), yaw_rad=math.pi / 2))
    assert abs(int(turned[240, 320]) - 2900) <= 1


def test_pitched_down_camera_sees_the_floor(tmp_path: Path) -> None:
    world = _world(tmp_path, "  []\n", floor=True)
    down = render_clean(MODEL, world, 0.0,
                        _camera(camera_mount((0, 0, 0), pitch_deg=-90), position=(0, 0, -2)))
    assert abs(int(down[240, 320]) - 2000) <= 1 and abs(int(down[0, 639]) - 2000) <= 1
    # looking ahead and level, the floor fills the lower half of the image only
    ahead = render_clean(MODEL, world, 0.0, _camera(position=(0, 0, -2)))
    assert (ahead[:230] == 0).all() and (ahead[470:] > 0).all()


def test_min_and_max_depth_give_no_data(tmp_path: Path) -> None:
    assert (render_clean(MODEL, _wall_north(tmp_path, 0.15), 0.0, _camera()) == 0).all()
    assert (render_clean(MODEL, _wall_north(tmp_path, 10.5), 0.0, _camera()) == 0).all()
    near = render_clean(MODEL, _wall_north(tmp_path, 0.2), 0.0, _camera())
    assert abs(int(near[240, 320]) - 200) <= 1
    assert abs(int(render_clean(MODEL, _wall_north(tmp_path, 5.5), 0.0, _camera())[240, 320])
               - 5500) <= 1
    short = CameraModel(max_depth_m=5.0).without_noise()
    assert (render_clean(short, _wall_north(tmp_path, 5.5), 0.0, _camera()) == 0).all()


def test_dropout_fraction(tmp_path: Path) -> None:
    model = CameraModel(noise=False, flying_pixel_band_px=0, dropout_fraction=0.05)
    image = render(model, _wall_north(tmp_path, 3.0), 0.0, _camera(), model.rng())
    assert (image == 0).mean() == pytest.approx(0.05, abs=0.005)
    assert set(np.unique(image)) <= {0, 3000}


def test_noise_at_three_metres_matches_intels_formula(tmp_path: Path) -> None:
    model = CameraModel(dropout_fraction=0.0, flying_pixel_band_px=0)
    image = render(model, _wall_north(tmp_path, 3.0), 0.0, _camera(), model.rng())
    expected_mm = 1000.0 * 3.0 ** 2 * 0.08 / (382.0 * 0.050)  # 37.7 mm
    assert model.depth_rms_m(3.0) * 1000.0 == pytest.approx(expected_mm)
    error = image.astype(float) - 3000.0
    assert expected_mm / 1.5 < error.std() < expected_mm * 1.5
    assert abs(error.mean()) < 2.0
    # and it grows with the square of the depth: a quarter at 1.5 m
    near = render(model, _wall_north(tmp_path, 1.5), 0.0, _camera(), model.rng())
    assert (near.astype(float) - 1500.0).std() == pytest.approx(expected_mm / 4, rel=0.2)


def test_flying_pixels_only_at_depth_edges(tmp_path: Path) -> None:
    world = _world(tmp_path, """\
  - {type: box, center_ned: [4.5, 0, 0], size_m: [1, 40, 40]}
  - {type: box, center_ned: [2.0, 0, 0], size_m: [0.2, 1.0, 1.0]}
""")
    model = CameraModel(noise=False, dropout_fraction=0.0, flying_pixel_band_px=2)
    clean = render_clean(model, world, 0.0, _camera()).astype(int)
    noisy = render(model, world, 0.0, _camera(), model.rng()).astype(int)
    changed = noisy != clean
    # the edges: neighbours more than 0.3 m apart, horizontally or vertically
    edge = np.zeros_like(changed)
    h = np.abs(np.diff(clean, axis=1)) > 300
    v = np.abs(np.diff(clean, axis=0)) > 300
    edge[:, :-1] |= h
    edge[:, 1:] |= h
    edge[:-1] |= v
    edge[1:] |= v
    near_edge = edge.copy()
    for shift in (1, 2):  # within the 2 px band
        near_edge[:, shift:] |= edge[:, :-shift]
        near_edge[:, :-shift] |= edge[:, shift:]
        near_edge[shift:] |= edge[:-shift]
        near_edge[:-shift] |= edge[shift:]
    assert changed.sum() > 4 * 100  # the square's outline is about 4 x 190 px
    assert not (changed & ~near_edge).any()
    # flying pixels lie on the background side, between the two surfaces
    assert (clean[changed] == 4000).all()
    assert ((noisy[changed] > 1900) & (noisy[changed] < 4000)).all()


def test_flying_pixels_ignore_no_hit_pixels() -> None:
    z = np.full((4, 6), np.inf, dtype=np.float32)
    z[:, :3] = 2.0
    out = add_flying_pixels(z, 0.3, 2, np.random.default_rng(0))
    np.testing.assert_array_equal(out, z)


def test_d435_modes() -> None:
    assert CameraModel.d435(640, 480) == CameraModel()
    expected = {(1280, 720): 0.280, (848, 480): 0.195, (640, 480): 0.175, (640, 360): 0.150}
    for (w, h), min_depth in expected.items():
        model = CameraModel.d435(w, h)
        assert (model.width, model.height, model.min_depth_m) == (w, h, min_depth)
        assert (model.cx, model.cy) == (w / 2, h / 2)
    assert CameraModel.d435(848, 480).horizontal_fov_deg == pytest.approx(90.0)
    assert CameraModel().horizontal_fov_deg == pytest.approx(79.9, abs=0.1)
    with pytest.raises(CameraModelError, match="1024x768 is not a D435 depth mode"):
        CameraModel.d435(1024, 768)
    with pytest.raises(CameraModelError, match="dropout_fraction"):
        CameraModel(dropout_fraction=1.5)


def test_a_smaller_model_renders_the_same_geometry(tmp_path: Path) -> None:
    small = CameraModel(width=64, height=48, fx=38.2, fy=38.2, cx=32, cy=24).without_noise()
    z = true_depth_m(small, _wall_north(tmp_path, 2.0), 0.0, _camera())
    assert z.shape == (48, 64)
    np.testing.assert_allclose(z, 2.0, atol=1e-5)
