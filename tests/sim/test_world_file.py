"""World files: every mistake is reported with the file, the YAML line and the field path."""

from __future__ import annotations

from pathlib import Path

import pytest

from avoidd.sim.world_file import BoxSpec, CylinderSpec, WorldError, parse_world_file

HEAD = """\
name: test
home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}
"""


def _write(tmp_path: Path, body: str, head: str = HEAD) -> Path:
    path = tmp_path / "x.yaml"
    path.write_text(head + body)
    return path


def _error(tmp_path: Path, body: str, head: str = HEAD) -> str:
    path = _write(tmp_path, body, head)
    with pytest.raises(WorldError) as info:
        parse_world_file(path)
    message = str(info.value)
    assert message.startswith(f"{path}:"), message
    return message[len(str(path)):]


def test_a_good_file_parses(tmp_path: Path) -> None:
    spec = parse_world_file(_write(tmp_path, """\
ceiling_m: 4
obstacles:
  - {type: box, center_ned: [10, 0, -1.5], size_m: [1, 4, 3], yaw_deg: 30}
  - {type: cylinder, base_ned: [5, 3, 0], radius_m: 0.3, height_m: 4}
moving:
  - {name: p, shape: {type: cylinder, radius_m: 0.3, height_m: 1.8},
     path_ned: [[6, -4, -0.9], [6, 4, -0.9]], speed_m_s: 1.2}
"""))
    assert spec.name == "test" and spec.floor is True and spec.ceiling_m == 4.0
    assert spec.obstacles[0] == BoxSpec((10.0, 0.0, -1.5), (1.0, 4.0, 3.0), 30.0)
    assert isinstance(spec.obstacles[1], CylinderSpec)
    # a moving shape is centred on its path point
    assert spec.moving[0].shape == CylinderSpec((0.0, 0.0, 0.9), 0.3, 1.8)


def test_negative_radius_names_line_and_field(tmp_path: Path) -> None:
    message = _error(tmp_path, """\
floor: true
ceiling_m: null
obstacles:
  - {type: box, center_ned: [10, 0, -1.5], size_m: [1, 4, 3]}
  - {type: cylinder, base_ned: [5, 3, 0],
     radius_m: -0.3, height_m: 4}
""")
    assert message == ":8: obstacles[1].radius_m: must be > 0, got -0.3"


def test_unknown_key_suggests_the_right_one(tmp_path: Path) -> None:
    message = _error(tmp_path, """\
obstacles:
  - type: sphere
    center_ned: [1, 2, -3]
    radius: 0.5
""")
    assert message == ":6: obstacles[0].radius: unknown key; did you mean 'radius_m'?"
    assert ":1: flor: unknown key; did you mean 'floor'?" in _error(tmp_path, "", "flor: true\n")


def test_wrong_types(tmp_path: Path) -> None:
    assert _error(tmp_path, "obstacles:\n  - {type: sphere, center_ned: [1, 2], radius_m: 1}\n") \
        == ":4: obstacles[0].center_ned: expected a list of 3 numbers, got 2 values"
    assert _error(tmp_path, "obstacles:\n  - {type: sphere, center_ned: [1, x, 2], "
                            "radius_m: 1}\n") \
        == ":4: obstacles[0].center_ned[1]: expected a number, got 'x'"
    assert _error(tmp_path, "floor: yes please\n") == \
        ":3: floor: expected true or false, got 'yes please'"
    assert _error(tmp_path, "obstacles: {type: box}\n") == \
        ":3: obstacles: expected a list, got a mapping"
    assert "YAML reads this as text" in _error(
        tmp_path, "obstacles:\n  - {type: sphere, center_ned: [1, 2, 3], radius_m: 1e3}\n")


def test_missing_fields_and_unknown_type(tmp_path: Path) -> None:
    assert _error(tmp_path, "obstacles:\n  - {type: cylinder, base_ned: [0, 0, 0], "
                            "radius_m: 1}\n") == \
        ":4: obstacles[0].height_m: required field is missing"
    assert _error(tmp_path, "obstacles:\n  - {center_ned: [0, 0, 0]}\n") == \
        ":4: obstacles[0].type: required field is missing"
    assert "unknown type 'bx' (expected one of box, cylinder, sphere, mesh); did you mean " \
           "'box'?" in _error(tmp_path, "obstacles:\n  - {type: bx}\n")
    assert _error(tmp_path, "", "name: x\n") == ":1: home: required field is missing"


def test_moving_obstacle_errors(tmp_path: Path) -> None:
    shape = "shape: {type: box, size_m: [0.5, 0.5, 1.8]}"
    assert _error(tmp_path, f"moving:\n  - {{name: p, {shape}, path_ned: [[1, 2, 3]], "
                            "speed_m_s: 1}\n") == \
        ":4: moving[0].path_ned: needs at least 2 points, got 1"
    assert _error(tmp_path, f"moving:\n  - {{name: p, {shape}, path_ned: [[1, 2, 3], [1, 3, 3]],"
                            " speed_m_s: 0}\n") == \
        ":4: moving[0].speed_m_s: must be > 0, got 0"
    assert _error(tmp_path, "moving:\n  - {name: p, shape: {type: box, size_m: [1, 1, 1], "
                            "center_ned: [0, 0, 0]}, path_ned: [[0, 0, 0], [1, 0, 0]], "
                            "speed_m_s: 1}\n") == \
        ":4: moving[0].shape.center_ned: unknown key (expected one of type, size_m, yaw_deg)"
    twice = (f"  - {{name: p, {shape}, path_ned: [[0, 0, 0], [1, 0, 0]], speed_m_s: 1}}\n")
    assert _error(tmp_path, "moving:\n" + twice + twice) == \
        ":5: moving[1].name: duplicate moving obstacle name 'p'"


def test_mesh_path_is_checked(tmp_path: Path) -> None:
    assert _error(tmp_path, "obstacles:\n  - {type: mesh, path: nope.obj, "
                            "position_ned: [0, 0, 0]}\n") == \
        f":4: obstacles[0].path: mesh file '{tmp_path / 'nope.obj'}' does not exist"
    (tmp_path / "m.dae").write_text("")
    assert "mesh must be one of .obj, .stl, .ply" in _error(
        tmp_path, "obstacles:\n  - {type: mesh, path: m.dae, position_ned: [0, 0, 0]}\n")


def test_syntax_errors_and_duplicates(tmp_path: Path) -> None:
    assert _error(tmp_path, "obstacles: [\n  {type: box\n").startswith(":5: YAML syntax error")
    assert _error(tmp_path, "floor: true\nfloor: false\n") == ":4: floor: duplicate key"
    assert _error(tmp_path, "ceiling_m: -4\n") == ":3: ceiling_m: must be > 0, got -4"
    assert _error(tmp_path, "", "") == ":1: the world file is empty"
    assert _error(tmp_path, "", "home: {lat_deg: 95, lon_deg: 0, alt_m: 0}\n") == \
        ":1: home.lat_deg: must be within [-90, 90], got 95"


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="cannot read world file"):
        parse_world_file(tmp_path / "missing.yaml")
