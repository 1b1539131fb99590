"""The live view's messages: what each builder makes of what the daemon knows, row by row,
and that every message fits the JSON Schema its channel advertises (a field the schema does
not name is one Foxglove would not show)."""

from __future__ import annotations

import base64
import json
import math

import cv2
import numpy as np
import pytest

from avoidd.geometry import rotation_from_euler
from avoidd.sensing.frame import DepthFrame, Intrinsics
from avoidd.sensing.quaternion import rotation_from_quaternion
from avoidd.view import messages as m
from avoidd.view.depth import depth_preview, grey_depth, preview_factor


def _q(d: dict) -> np.ndarray:
    return np.array([d["w"], d["x"], d["y"], d["z"]])


@pytest.mark.parametrize(("t_s", "sec", "nsec"), [
    (0.0, 0, 0), (1.5, 1, 500_000_000), (1766660000.000000001, 1766660000, 0),
    (2.0000000004, 2, 0), (-3.0, 0, 0), (0.999999999, 0, 999_999_999)])
def test_stamp_splits_seconds_and_nanoseconds(t_s, sec, nsec):
    assert m.stamp(t_s) == {"sec": sec, "nsec": nsec}


@pytest.mark.parametrize(("ned", "map_xyz"), [
    ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),     # north stays x
    ((0.0, 1.0, 0.0), (0.0, -1.0, 0.0)),    # east is -y (y points west)
    ((0.0, 0.0, -2.5), (0.0, 0.0, 2.5)),    # 2.5 m up is z = 2.5
])
def test_ned_hangs_under_the_z_up_map_frame(ned, map_xyz):
    r = rotation_from_quaternion(_q(m.NED_IN_MAP))
    np.testing.assert_allclose(r @ np.array(ned), map_xyz, atol=1e-12)


@pytest.mark.parametrize(("roll", "pitch", "yaw"), [
    (0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), (0.1, -0.2, 3.0), (0.0, 0.0, -math.pi)])
def test_the_attitude_quaternion_is_the_body_in_ned(roll, pitch, yaw):
    q = m.attitude_quaternion(roll, pitch, yaw)
    np.testing.assert_allclose(rotation_from_quaternion(_q(q)),
                               rotation_from_euler(roll, pitch, yaw), atol=1e-5)


def test_transforms_chain_map_ned_body():
    msg = m.transforms(10.0, (1.0, 2.0, -3.0), 0.0, 0.0, 0.5)
    (ned, body) = msg["transforms"]
    assert (ned["parent_frame_id"], ned["child_frame_id"]) == ("map", "ned")
    assert (body["parent_frame_id"], body["child_frame_id"]) == ("ned", "body")
    assert body["translation"] == {"x": 1.0, "y": 2.0, "z": -3.0}
    assert body["timestamp"] == {"sec": 10, "nsec": 0}


@pytest.mark.parametrize(("path", "reference", "holding_at", "lines", "spheres"), [
    (((0, 0, -2), (5, 0, -2), (5, 5, -2)), (1.0, 0.0, -2.0), None, 1, [0.25]),
    (((0, 0, -2),), (1.0, 0.0, -2.0), None, 0, [0.25]),  # one point is no line
    (None, (math.nan, 0.0, -2.0), None, 0, []),         # a velocity setpoint: no reference
    (None, None, (3.0, 3.0, -2.0), 0, [0.35]),          # holding: the held point
    (None, None, None, 0, []),                           # nothing: the entity empties
])
def test_plan_shows_the_path_the_reference_and_the_hold(path, reference, holding_at, lines,
                                                        spheres):
    (entity,) = m.plan(1.0, path, reference, holding_at)["entities"]
    assert entity["id"] == "plan" and entity["frame_id"] == "ned"
    assert len(entity["lines"]) == lines
    if lines:
        assert [(p["x"], p["y"], p["z"]) for p in entity["lines"][0]["points"]] == \
            [tuple(float(c) for c in p) for p in path]
    assert [s["size"]["x"] for s in entity["spheres"]] == spheres


def _sectors(**at: int) -> np.ndarray:
    d = np.full(72, 801, dtype=np.uint16)  # max_cm + 1: nothing there
    for i, cm in at.items():
        d[int(i[1:])] = cm
    return d


@pytest.mark.parametrize(("yaw", "sectors", "near", "far", "bearing_deg"), [
    (0.0, {"s0": 100}, 1, 0, 0.0),                 # 1 m ahead, near: red
    (0.0, {"s18": 300}, 0, 1, 90.0),               # sector 18 is 90 deg right: east
    (math.pi / 2, {"s0": 300}, 0, 1, 90.0),        # facing east, ahead is east
    (0.0, {"s36": 65535}, 0, 0, None),             # unknown: nothing drawn
    (0.0, {}, 0, 0, None),                         # all clear: nothing drawn
])
def test_sector_arcs_sit_at_their_bearing_and_distance(yaw, sectors, near, far, bearing_deg):
    msg = m.sector_arcs(1.0, (10.0, 20.0, -2.0), yaw, _sectors(**sectors), 800)
    lines = msg["entities"][0]["lines"]
    colours = [line["color"]["g"] for line in lines]
    assert colours.count(0.1) == near and colours.count(0.75) == far
    if bearing_deg is None:
        assert lines == []
        return
    (line,) = lines
    assert line["type"] == 2  # a line list: one arc per sector
    ends = np.array([(p["x"] - 10.0, p["y"] - 20.0, p["z"]) for p in line["points"]])
    mid = ends.mean(axis=0)
    assert math.degrees(math.atan2(mid[1], mid[0])) % 360 == pytest.approx(bearing_deg, abs=0.5)
    r = float(next(iter(sectors.values()))) / 100
    np.testing.assert_allclose(np.hypot(ends[:, 0], ends[:, 1]), [r, r], atol=1e-3)
    assert set(ends[:, 2]) == {-2.0}


def test_voxel_cloud_packs_float32_xyz_that_decode_back():
    pts = np.array([[1.05, -2.25, -0.35], [0.0, 0.0, -1.0]])
    msg = m.voxel_cloud(1.0, pts)
    assert msg["point_stride"] == 12
    assert [(f["name"], f["offset"], f["type"]) for f in msg["fields"]] == [
        ("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    back = np.frombuffer(base64.b64decode(msg["data"]), dtype="<f4").reshape(-1, 3)
    np.testing.assert_allclose(back, pts, atol=1e-6)
    assert m.voxel_cloud(1.0, np.empty((0, 3)))["data"] == ""


def test_health_says_the_verdict_and_the_drops():
    msg = m.health(1.0, "hold", ("camera lost 1.5 s",), "active", True, 4, {"/avoidd/depth": 2})
    assert (msg["action"], msg["reasons"], msg["phase"], msg["holding"]) == (
        "hold", ["camera lost 1.5 s"], "active", True)
    assert msg["dropped"] == {"/avoidd/depth": 2}


def test_encode_refuses_what_json_cannot_carry():
    assert m.encode({"a": 1.5}) == b'{"a":1.5}'
    with pytest.raises(ValueError):
        m.encode({"a": math.nan})


def _conforms(value, schema: dict, where: str) -> None:
    kind = schema.get("type")
    if kind == "object" and "properties" in schema:
        assert isinstance(value, dict), where
        unknown = set(value) - set(schema["properties"])
        assert not unknown, f"{where}: {unknown} not in the schema"
        for key, item in value.items():
            _conforms(item, schema["properties"][key], f"{where}.{key}")
    elif kind == "object":
        assert isinstance(value, dict), where
    elif kind == "array":
        assert isinstance(value, list), where
        for i, item in enumerate(value):
            _conforms(item, schema["items"], f"{where}[{i}]")
    elif kind == "number":
        assert isinstance(value, (int, float)) and not isinstance(value, bool), where
    elif kind == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), where
    elif kind == "string":
        assert isinstance(value, str), where
    elif kind == "boolean":
        assert isinstance(value, bool), where


def _png() -> bytes:
    return cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes()


EVERY_MESSAGE = {
    m.TOPIC_TF: m.transforms(1.0, (1, 2, -3), 0.1, 0.2, 0.3),
    m.TOPIC_POSE: m.vehicle_pose(1.0, (1, 2, -3), 0.1, 0.2, 0.3),
    m.TOPIC_HEALTH: m.health(1.0, "ok", (), "active", False, 4, {"/tf": 0}),
    m.TOPIC_PLAN: m.plan(1.0, ((0, 0, -2), (1, 0, -2)), (0.5, 0, -2), (0, 0, -2)),
    m.TOPIC_SECTORS: m.sector_arcs(1.0, (0, 0, -2), 0.0, _sectors(s0=100, s9=400), 800),
    m.TOPIC_TRACK: m.track(1.0, [(0, 0, 0), (0, 0, -1)]),
    m.TOPIC_VOXELS: m.voxel_cloud(1.0, np.ones((3, 3))),
    m.TOPIC_DEPTH: m.depth_image(1.0, _png()),
}


@pytest.mark.parametrize("topic", sorted(m.SCHEMAS))
def test_every_message_fits_its_channels_schema(topic):
    name, schema = m.SCHEMAS[topic]
    assert schema["title"] == name
    message = EVERY_MESSAGE[topic]
    _conforms(json.loads(m.encode(message)), schema, topic)


def test_the_bytes_fields_are_marked_base64_for_foxglove():
    for topic in (m.TOPIC_VOXELS, m.TOPIC_DEPTH):
        assert m.SCHEMAS[topic][1]["properties"]["data"]["contentEncoding"] == "base64"


# --- the depth preview --------------------------------------------------------------------

@pytest.mark.parametrize(("width", "max_width", "factor"), [
    (640, 160, 4), (640, 640, 1), (640, 200, 4), (848, 160, 6), (100, 160, 1)])
def test_the_preview_decimates_to_at_most_the_width(width, max_width, factor):
    assert preview_factor(width, max_width) == factor


@pytest.mark.parametrize(("units", "grey"), [
    (0, 0),        # no return: black
    (1, 255),      # 1 mm: brightest
    (2500, 128),   # half the range
    (5000, 1),     # at the range
    (9000, 1),     # beyond: still a return, dimmest
])
def test_near_is_bright_and_no_return_is_black(units, grey):
    got = grey_depth(np.array([[units]], np.uint16), 0.001, 5.0)
    assert int(got[0, 0]) == pytest.approx(grey, abs=1)


def test_the_preview_is_a_png_of_the_decimated_frame():
    intr = Intrinsics(640, 480, 382.0, 382.0, 320.0, 240.0, 0.001)
    depth = np.full((480, 640), 2000, np.uint16)
    depth[:, :320] = 0
    frame = DepthFrame.checked(depth, intr, 12.5, 7)
    preview = depth_preview(frame, 160, 5.0)
    assert (preview.width, preview.height, preview.t_s, preview.seq) == (160, 120, 12.5, 7)
    image = cv2.imdecode(np.frombuffer(preview.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image.shape == (120, 160) and image.dtype == np.uint8
    assert image[:, :80].max() == 0 and image[:, 80:].min() == int(grey_depth(
        np.array([[2000]], np.uint16), 0.001, 5.0)[0, 0])
    assert len(preview.png) < 2000  # flat regions compress to almost nothing
