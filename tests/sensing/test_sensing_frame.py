import math

import numpy as np
import pytest
from sensing_helpers import SMALL

from avoidd.sensing.filters import back_project
from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics


@pytest.mark.parametrize(("field", "value"), [
    ("fx", math.nan), ("fy", math.inf), ("fx", 0.0), ("fy", -1.0), ("cx", math.nan),
    ("cx", 33.0), ("cy", -0.5), ("width", 0), ("height", -2), ("depth_scale_m", 0.0),
    ("depth_scale_m", math.nan),
])
def test_bad_intrinsics_name_the_field(field, value):
    fields = SMALL.as_dict() | {field: value}
    with pytest.raises(FrameError, match=field):
        Intrinsics(**fields).validate()


def test_good_intrinsics_validate_and_round_trip():
    assert SMALL.validate() is SMALL
    assert Intrinsics.from_dict(SMALL.as_dict()) == SMALL
    with pytest.raises(FrameError, match="unknown"):
        Intrinsics.from_dict(SMALL.as_dict() | {"fxx": 1.0})


def test_checked_frame_accepts_a_good_frame():
    depth = np.zeros((24, 32), np.uint16)
    frame = DepthFrame.checked(depth, SMALL, 1.5, 7)
    assert frame.t_s == 1.5 and frame.seq == 7 and frame.depth is depth


@pytest.mark.parametrize(("depth", "message"), [
    (np.zeros((24, 32), np.float32), "uint16"),
    (np.zeros((24, 32), np.int16), "uint16"),
    (np.zeros((32, 24), np.uint16), "intrinsics say"),
    (np.zeros((24, 31), np.uint16), "intrinsics say"),
    (np.zeros((24, 32, 1), np.uint16), "2-D"),
    (np.zeros((24, 64), np.uint16)[:, ::2], "contiguous"),
    ([[0] * 32] * 24, "numpy"),
])
def test_checked_frame_rejects_bad_depth(depth, message):
    with pytest.raises(FrameError, match=message):
        DepthFrame.checked(depth, SMALL, 0.0, 0)


@pytest.mark.parametrize("t_s", [math.nan, math.inf, None, "1.0"])
def test_checked_frame_rejects_bad_time(t_s):
    with pytest.raises(FrameError, match="t_s"):
        DepthFrame.checked(np.zeros((24, 32), np.uint16), SMALL, t_s, 0)


def test_checked_frame_rejects_nan_intrinsics():
    bad = Intrinsics(32, 24, math.nan, 30.0, 16.0, 12.0, 0.001)
    with pytest.raises(FrameError, match="fx"):
        DepthFrame.checked(np.zeros((24, 32), np.uint16), bad, 0.0, 0)


def test_decimated_intrinsics_put_each_pixel_on_its_block_centre():
    intr = Intrinsics(640, 480, 385.0, 380.0, 321.3, 238.7, 0.001)
    small = intr.decimated(2)
    assert (small.width, small.height) == (320, 240)
    points = back_project(np.full((240, 320), 3000, np.uint16), small)
    u = np.tile(np.arange(320), 240) * 2 + 0.5  # block centres in the full image
    v = np.repeat(np.arange(240), 320) * 2 + 0.5
    assert np.allclose(points[:, 0], 3.0 * (u - intr.cx) / intr.fx, atol=1e-5)
    assert np.allclose(points[:, 1], 3.0 * (v - intr.cy) / intr.fy, atol=1e-5)
