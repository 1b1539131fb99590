
import numpy as np
import pytest
import shipped_settings
from synthetic_depth import (
    D435_640,
    Rect,
    default_scene,
    noisy_depth,
    render_depth,
    spurious_fraction,
)

from avoidd.geometry import Pose, camera_mount
from avoidd.sensing.filters import (
    back_project,
    drop_airframe,
    filter_depth,
    process,
    voxel_centres,
)
from avoidd.sensing.frame import DepthFrame, FrameError

SETTINGS = shipped_settings.filters()
FORWARD = camera_mount((0.0, 0.0, 0.0))


def _frame(depth, intrinsics=D435_640):
    return DepthFrame.checked(depth, intrinsics, 0.0, 0)


def _at(altitude_m, yaw_rad=0.0):
    body = Pose.from_euler((0.0, 0.0, -altitude_m), 0.0, 0.0, yaw_rad)
    return body.compose(FORWARD), body


def _on_grid(points, voxel_m):
    k = points / voxel_m - 0.5
    return np.allclose(k, np.round(k), atol=1e-9)


def _depth_of(scene, intrinsics=D435_640):
    z = render_depth(scene, intrinsics)
    return np.round(z / intrinsics.depth_scale_m).astype(np.uint16)


def test_plane_three_metres_ahead_gives_voxels_on_the_grid_near_three():
    depth = np.full((480, 640), 3000, np.uint16)
    camera, body = _at(2.0)
    result = process(_frame(depth), camera, body, SETTINGS)
    assert len(result.points_world) > 100
    assert result.points_world.dtype == np.float64
    assert _on_grid(result.points_world, 0.1)
    north = result.points_world[:, 0]
    assert np.all(np.abs(north - 3.0) <= 0.1)
    assert result.raw_points == 640 * 480
    assert result.origin_world == pytest.approx([0.0, 0.0, -2.0])


def test_voxel_centres_are_octomaps():
    octomap = pytest.importorskip("octomap")
    rng = np.random.default_rng(1)
    points = rng.uniform(-3, 3, size=(5000, 3))
    centres = voxel_centres(points, 0.1, 1)
    tree = octomap.OcTree(0.1)
    for c in centres[:200]:
        assert np.allclose(tree.keyToCoord(tree.coordToKey(c)), c, atol=1e-6)
    # Every point lies in the voxel whose centre was returned for it.
    assert len(centres) == len(np.unique(np.floor(points / 0.1), axis=0))


def test_voxel_centres_keep_only_voxels_with_enough_points():
    points = np.array([[0.01, 0.01, 0.01], [0.02, 0.03, 0.04], [0.55, 0.0, 0.0],
                       [-0.01, -0.01, -0.01]])
    assert voxel_centres(points, 0.1, 2).tolist() == [[0.05, 0.05, 0.05]]
    assert len(voxel_centres(points, 0.1, 1)) == 3
    assert voxel_centres(np.empty((0, 3)), 0.1, 1).shape == (0, 3)


def test_airframe_box_removes_the_vehicles_own_points():
    # A propeller guard 0.3 m ahead of the camera (inside the box) in front of a wall at 3 m.
    depth = np.full((480, 640), 3000, np.uint16)
    depth[200:280, 280:360] = 300
    camera, body = _at(2.0)
    near = shipped_settings.filters(min_depth_m=0.2)
    bare = shipped_settings.filters(min_depth_m=0.2, airframe_box_m=(0.0, 0.0, 0.0))
    without_box = process(_frame(depth), camera, body, bare).points_world
    with_box = process(_frame(depth), camera, body, near).points_world
    assert np.any(without_box[:, 0] < 0.5)
    assert not np.any(with_box[:, 0] < 0.5)
    assert len(with_box) > 100


def test_drop_airframe_works_in_the_body_frame():
    body = Pose.from_euler((10.0, 5.0, -2.0), 0.0, 0.0, np.pi / 2)  # facing east
    points = np.array([[10.0, 5.3, -2.0], [10.3, 5.0, -2.0], [10.0, 5.0, -2.25]])
    kept = drop_airframe(points, body, (0.35, 0.2, 0.2))
    # Forward is east here: 0.3 m east is inside, 0.3 m north is outside (half y = 0.2).
    assert kept.tolist() == [[10.3, 5.0, -2.0], [10.0, 5.0, -2.25]]


def test_ground_near_take_off_is_not_an_obstacle():
    floor_and_wall = [Rect((0.0, 0.3, 2.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), 6.0, 2.0),
                      Rect((0.0, 0.0, 4.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6.0, 4.0)]
    depth = _depth_of(floor_and_wall)
    camera, body = _at(0.3)  # on the pad, camera 0.3 m above it: floor at down = 0
    landed = process(_frame(depth), camera, body, SETTINGS).points_world
    assert len(landed) > 100
    assert not np.any(landed[:, 2] > -0.1)  # no floor voxels (centres at -0.05, 0.05)
    flying = process(_frame(depth), camera, body, shipped_settings.filters(ground_near_m=0.2))
    assert np.sum(flying.points_world[:, 2] > -0.1) > 100  # the floor is seen as it is


def test_noisy_frame_spurious_fraction():
    """The filters remove the flying pixels a noisy D435 frame has (its time per frame is
    bench/perception.py's to measure, not a test's)."""
    depth = noisy_depth(D435_640, seed=0)
    camera, body = _at(3.0)
    result = process(_frame(depth), camera, body, SETTINGS)
    scene = default_scene()
    spurious = spurious_fraction(camera.inverse().apply(result.points_world), scene)
    raw = spurious_fraction(back_project(depth, D435_640).astype(float), scene)
    assert raw > 0.002  # the frame does have flying pixels to remove
    assert spurious <= 0.005
    assert len(result.points_world) > 2000
    assert result.kept_points <= result.raw_points


@pytest.mark.parametrize("value", [0, 65535])
def test_all_zero_or_all_max_frames_give_an_empty_result(value):
    depth = np.full((480, 640), value, np.uint16)
    camera, body = _at(2.0)
    result = process(_frame(depth), camera, body, SETTINGS)
    assert result.empty and result.points_world.shape == (0, 3)
    assert result.kept_points == 0
    assert result.raw_points == (0 if value == 0 else 640 * 480)


def test_filter_depth_steps():
    depth = np.full((480, 640), 2000, np.uint16)
    depth[:, :10] = 100  # nearer than min_depth
    depth[:, -20:-10] = 6000  # beyond max_depth: kept, to carve free space
    depth[:, -10:] = 12000  # beyond free_space_depth_m: no use at all
    depth[100:110, 300:310] = 3500  # a far patch: its border pixels are edge pixels
    raw = shipped_settings.filters(median_ksize=0, decimation=1)
    out, intr = filter_depth(depth, raw, D435_640)
    assert not out[:, :10].any() and not out[:, -10:].any()
    assert out[:, -18:-12].all()
    assert out[105, 200] == 2000
    assert out[100, 305] == 0 and out[99, 305] == 0  # both sides of the depth edge
    assert out[105, 305] == 3500  # the patch's inside survives
    dec, dintr = filter_depth(depth, SETTINGS, D435_640)
    assert dec.shape == (240, 320) and (dintr.width, dintr.height) == (320, 240)
    assert dintr.fx == D435_640.fx / 2


def test_flying_pixel_between_two_surfaces_is_dropped():
    depth = np.full((480, 640), 4000, np.uint16)
    depth[:, :320] = 2000
    depth[:, 320] = 3000  # a column of flying pixels on the edge
    out, _ = filter_depth(depth, shipped_settings.filters(median_ksize=0, decimation=1), D435_640)
    assert not out[:, 320].any()
    assert out[:, 100].all() and out[:, 500].all()


def test_bad_settings_name_the_field():
    with pytest.raises(FrameError, match="median_ksize"):
        shipped_settings.filters(median_ksize=7).validate()
    with pytest.raises(FrameError, match="min_depth_m"):
        shipped_settings.filters(min_depth_m=6.0).validate()
    with pytest.raises(FrameError, match="decimation"):
        shipped_settings.filters(decimation=3).validate()
    assert SETTINGS.validate() is SETTINGS


def test_open3d_baseline_leaves_more_spurious_points():
    pytest.importorskip("open3d")
    from baseline_open3d import compare_on_synthetic

    report = compare_on_synthetic(repeats=1)
    print(report)
    assert report["ours_spurious"] <= 0.005
    assert report["open3d_spurious"] > report["ours_spurious"]


def test_readings_beyond_the_obstacle_range_only_carve_free_space():
    depth = np.full((480, 640), 8000, np.uint16)  # open space: a wall 8 m away
    depth[:, :320] = 2000
    body = Pose.from_euler((0.0, 0.0, -1.5), 0.0, 0.0, 0.0)
    result = process(DepthFrame.checked(depth, D435_640, 0.0, 0),
                     body.compose(camera_mount((0.0, 0.0, 0.0))), body, SETTINGS)
    assert len(result.points_world) and np.all(result.points_world[:, 0] < 2.2)
    # Free-space ends are cut to the carve radius: beyond the map's range, so they mark
    # nothing occupied, and one per voxel there.
    ranges = np.linalg.norm(result.free_world - result.origin_world, axis=1)
    assert len(result.free_world) and np.all(np.abs(ranges - SETTINGS.carve_radius_m) < 0.1)
    assert len(np.unique(np.floor(result.free_world / 0.1), axis=0)) == len(result.free_world)
    assert len(result.rays_world) == len(result.points_world) + len(result.free_world)
