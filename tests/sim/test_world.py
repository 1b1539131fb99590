"""The world's geometry queries: moving obstacles, distances, clearances, outlines, meshes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avoidd.sim.world import World, load_world
from avoidd.sim.world_file import WorldError

HOME = "home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}\n"


def _world(tmp_path: Path, body: str, name: str = "w.yaml") -> World:
    path = tmp_path / name
    path.write_text(HOME + body)
    return load_world(path)


@pytest.fixture
def box_world(tmp_path: Path) -> World:
    return _world(tmp_path, """\
floor: false
obstacles:
  - {type: box, center_ned: [10, 0, -1.5], size_m: [1, 4, 3]}
""")


def test_distance_to_surface_of_a_box(box_world: World) -> None:
    points = np.array([
        [8.0, 0.0, -1.5],   # 1.5 m south of the south face
        [10.0, 0.0, -4.0],  # 1 m above the top
        [8.0, 3.0, -1.5],   # off the south-east vertical edge
        [10.0, 0.0, -1.5],  # inside: 0.5 m from the nearest face
        [10.5, 0.0, -1.5],  # on the north face
    ])
    d = box_world.distance_to_surface(points, 0.0)
    np.testing.assert_allclose(d, [1.5, 1.0, math.hypot(1.5, 1.0), 0.5, 0.0], atol=1e-5)


def test_floor_and_ceiling_count_as_surfaces(tmp_path: Path) -> None:
    w = _world(tmp_path, "floor: true\nceiling_m: 4\nobstacles: []\n")
    d = w.distance_to_surface(np.array([[3.0, 2.0, -0.5], [0.0, 0.0, -3.0]]), 0.0)
    np.testing.assert_allclose(d, [0.5, 1.0], atol=1e-5)
    empty = _world(tmp_path, "floor: false\n", "empty.yaml")
    assert np.isinf(empty.distance_to_surface(np.zeros((1, 3)), 0.0)).all()


def test_box_clearance(box_world: World) -> None:
    half = np.array([0.3, 0.3, 0.1])
    assert box_world.box_clearance([8.0, 0.0, -1.5], half, 0.0, 0.0) == pytest.approx(1.2)
    assert box_world.box_clearance([9.3, 0.0, -1.5], half, 0.0, 0.0) == pytest.approx(-0.1)
    # a long thin vehicle turned 90 degrees no longer reaches the box
    long = np.array([1.0, 0.1, 0.1])
    assert box_world.box_clearance([8.6, 0.0, -1.5], long, 0.0, 0.0) < 0.0
    assert box_world.box_clearance([8.6, 0.0, -1.5], long, math.pi / 2, 0.0) == \
        pytest.approx(0.8)


def test_box_clearance_floor_and_ceiling(tmp_path: Path) -> None:
    w = _world(tmp_path, "ceiling_m: 4\n")
    half = np.array([0.3, 0.3, 0.1])
    assert w.box_clearance([0.0, 0.0, -3.5], half, 0.0, 0.0) == pytest.approx(0.4)
    assert w.box_clearance([0.0, 0.0, -0.1], half, 0.0, 0.0) == pytest.approx(3.8)
    assert w.box_clearance([0.0, 0.0, -0.1], half, 0.0, 0.0, include_floor=True) == \
        pytest.approx(0.0)


def test_moving_person_follows_the_closed_polyline(tmp_path: Path) -> None:
    w = _world(tmp_path, """\
floor: false
moving:
  - name: person1
    shape: {type: box, size_m: [0.5, 0.5, 1.8]}
    path_ned: [[6, -4, -0.9], [6, 4, -0.9]]
    speed_m_s: 1.2
  - name: lap
    shape: {type: sphere, radius_m: 0.2}
    path_ned: [[0, 0, -2], [4, 0, -2], [4, 3, -2]]
    speed_m_s: 1.0
""")
    at = w.moving_positions
    np.testing.assert_allclose(at(0.0)["person1"], [6, -4, -0.9])
    np.testing.assert_allclose(at(2.0)["person1"], [6, -1.6, -0.9])
    np.testing.assert_allclose(at(8 / 1.2)["person1"], [6, 4, -0.9], atol=1e-9)
    np.testing.assert_allclose(at(10.0)["person1"], [6, 0, -0.9], atol=1e-9)  # walking back
    np.testing.assert_allclose(at(40 / 3 + 2.0)["person1"], [6, -1.6, -0.9], atol=1e-9)
    # a triangle 4 + 3 + 5 = 12 m: after 9.5 m it is half-way along the closing side
    np.testing.assert_allclose(at(9.5)["lap"], [2, 1.5, -2], atol=1e-9)
    # the geometry moves with it: 1 m west of the person's west face at t = 2 s
    d = w.distance_to_surface(np.array([[6.0, -1.6 - 0.25 - 1.0, -0.9]]), 2.0)
    assert d[0] == pytest.approx(1.0, abs=1e-5)
    assert w.box_clearance([6.0, -3.1, -0.9], [0.25, 0.25, 0.25], 0.0, 2.0) == \
        pytest.approx(1.0, abs=1e-3)
    outline = w.outlines_at(2.0)[0]
    np.testing.assert_allclose(outline.mean(axis=0), [6.0, -1.6], atol=1e-9)


def test_scenes_are_cached_for_static_worlds_and_rebuilt_for_moving(
        box_world: World, tmp_path: Path) -> None:
    assert box_world.scene_at(0.0) is box_world.scene_at(5.0)
    w = load_world(Path(__file__).parents[2] / "worlds" / "walking_people.yaml")
    first = w.scene_at(1.0)
    assert w.scene_at(1.0) is first and w.scene_at(1.1) is not first


def test_outlines(tmp_path: Path) -> None:
    w = _world(tmp_path, """\
obstacles:
  - {type: box, center_ned: [10, 0, -1.5], size_m: [2, 4, 3], yaw_deg: 90}
  - {type: cylinder, base_ned: [5, 3, 0], radius_m: 0.5, height_m: 4}
""")
    box, cylinder = w.outlines_at(0.0)
    np.testing.assert_allclose(np.sort(box[:, 0]), [8, 8, 12, 12], atol=1e-9)  # turned
    np.testing.assert_allclose(np.sort(box[:, 1]), [-1, -1, 1, 1], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(cylinder - [5, 3], axis=1), 0.5)


def test_mesh_obstacle_is_z_up_and_placed(tmp_path: Path) -> None:
    # a unit cube drawn z-up, standing on z = 0, centred on x = y = 0
    v = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (0.0, 1.0)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    lines = [f"v {x} {y} {z}" for x, y, z in v]
    lines += [f"f {a} {b} {c}\nf {a} {c} {d}" for a, b, c, d in faces]
    (tmp_path / "cube.obj").write_text("\n".join(lines) + "\n")
    w = _world(tmp_path, """\
floor: false
obstacles:
  - {type: mesh, path: cube.obj, position_ned: [5, 1, 0], scale: 2.0}
""")
    d = w.distance_to_surface(np.array([[5.0, 1.0, -3.0], [5.0, 3.0, -1.0]]), 0.0)
    np.testing.assert_allclose(d, [1.0, 1.0], atol=1e-5)  # top at 2 m up, side at east 2
    assert w.box_clearance([5.0, 1.0, -1.0], [0.2, 0.2, 0.2], 0.0, 0.0) == 0.0  # inside
    assert w.box_clearance([5.0, 1.0, -3.0], [0.2, 0.2, 0.2], 0.0, 0.0) == \
        pytest.approx(0.8, abs=1e-6)
    hull = w.outlines_at(0.0)[0]
    np.testing.assert_allclose(np.sort(hull[:, 0]), [4, 4, 6, 6], atol=1e-6)
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(WorldError, match=r"w2.yaml:3: obstacles\[0\].path: no triangles"):
        _world(tmp_path, "obstacles:\n  - {type: mesh, path: empty.obj, "
                         "position_ned: [0, 0, 0]}\n", "w2.yaml")
