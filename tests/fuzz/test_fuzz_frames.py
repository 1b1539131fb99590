"""Property tests of depth frames where they enter: any array gives a checked frame or a
FrameError naming what is wrong with it, and any checked frame goes through the filters and
into the map without a crash deep in OpenCV, numpy or OctoMap. No return is no obstacle:
an all-zero or all-beyond-range frame marks nothing occupied."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shipped_settings
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from avoidd.config import default_config
from avoidd.geometry import camera_mount
from avoidd.perception.pipeline import PerceptionPipeline
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.filters import FilterSettings
from avoidd.sensing.frame import MIN_SIDE_PX, DepthFrame, FrameError, Intrinsics
from avoidd.sensing.v4l2_source import decode_z16
from avoidd.settings_from_config import filter_settings, map_settings

FAST = settings(max_examples=150, deadline=None)
SLOW = settings(max_examples=60, deadline=None)

U16_MAX = 65535
SIDES = st.integers(MIN_SIDE_PX, 48)
DTYPES = st.sampled_from([np.float32, np.float64, np.uint8, np.int16, np.int32, np.uint32,
                          np.bool_, np.dtype(">u2"), np.complex64])


@st.composite
def intrinsics(draw: st.DrawFn, width: int | None = None,
               height: int | None = None) -> Intrinsics:
    w = draw(SIDES) if width is None else width
    h = draw(SIDES) if height is None else height
    return Intrinsics(w, h, draw(st.floats(5.0, 200.0)), draw(st.floats(5.0, 200.0)),
                      draw(st.floats(0.0, w)), draw(st.floats(0.0, h)),
                      draw(st.sampled_from([0.001, 0.0001, 0.00025, 0.01])))


def contents(shape: tuple[int, ...]) -> st.SearchStrategy[np.ndarray]:
    """No returns, all saturated, one value, or anything: the cases a camera really sends."""
    return st.one_of(
        st.just(np.zeros(shape, np.uint16)),
        st.just(np.full(shape, U16_MAX, np.uint16)),
        st.integers(0, U16_MAX).map(lambda v: np.full(shape, v, np.uint16)),
        hnp.arrays(np.uint16, shape, elements=st.integers(0, U16_MAX)),
        st.integers(0, 2**32 - 1).map(
            lambda seed: np.random.default_rng(seed).integers(0, U16_MAX + 1, shape,
                                                              dtype=np.uint16)),
    )


@st.composite
def arrays(draw: st.DrawFn, intr: Intrinsics) -> tuple[object, set[str]]:
    """An array for `intr` with zero or more defects, and the names of the defects."""
    h, w = intr.height, intr.width
    defects: set[str] = set()
    kind = draw(st.sampled_from(["good", "good", "shape", "dtype", "channels", "empty",
                                 "strided", "fortran", "list", "1-D"]))
    if kind == "list":
        return [[0] * w] * h, {"numpy"}
    shape: tuple[int, ...] = (h, w)
    if kind == "shape":
        shape = draw(st.sampled_from([(w, h), (h + 1, w), (h, w - 1), (2 * h, 2 * w)]))
        if shape != (h, w):
            defects.add("shape")
    elif kind == "empty":
        shape = (0, 0)
        defects.add("shape")
    elif kind == "channels":
        shape = (h, w, draw(st.sampled_from([1, 3, 4])))
        defects.add("2-D")
    elif kind == "1-D":
        shape = (h * w,)
        defects.add("2-D")
    depth = draw(contents(shape))
    if kind == "dtype":
        depth = depth.astype(draw(DTYPES))
        defects.add("uint16")
    elif kind == "strided":
        depth = np.repeat(depth, 2, axis=1)[:, ::2]
        defects.add("contiguous")
    elif kind == "fortran" and h != w:
        depth = np.asfortranarray(depth)
        defects.add("contiguous")
    return depth, defects


MESSAGE = {"shape": "intrinsics say", "2-D": "2-D", "uint16": "uint16",
           "contiguous": "contiguous", "numpy": "numpy array"}


@FAST
@given(st.data())
def test_any_array_is_a_frame_or_an_error_naming_its_problem(data: st.DataObject) -> None:
    intr = data.draw(intrinsics())
    depth, defects = data.draw(arrays(intr))
    try:
        frame = DepthFrame.checked(depth, intr, 1.0, 3)  # type: ignore[arg-type]
    except FrameError as err:
        assert defects, f"a good frame was refused: {err}"
        assert any(MESSAGE[d] in str(err) for d in defects), (defects, str(err))
        return
    assert not defects, f"accepted with {defects}"
    assert frame.depth.dtype == np.uint16 and frame.depth.flags.c_contiguous
    assert frame.depth.shape == (intr.height, intr.width)


BAD_INTRINSICS = st.sampled_from([
    ("width", 0), ("width", MIN_SIDE_PX - 1), ("height", 1), ("width", True), ("width", 32.0),
    ("fx", math.nan), ("fy", math.inf), ("fx", -1.0), ("fx", 0.0), ("cx", math.nan),
    ("cx", -0.1), ("cy", 1e9), ("depth_scale_m", 0.0), ("depth_scale_m", math.nan),
    ("depth_scale_m", "0.001"), ("cy", None),
])


@FAST
@given(intrinsics(), BAD_INTRINSICS)
def test_bad_intrinsics_are_an_error_naming_the_field(intr: Intrinsics,
                                                      bad: tuple[str, object]) -> None:
    name, value = bad
    broken = Intrinsics(**(intr.as_dict() | {name: value}))
    depth = np.zeros((intr.height, intr.width), np.uint16)
    with pytest.raises(FrameError, match=rf"intrinsics\.{name}"):
        DepthFrame.checked(depth, broken, 0.0, 0)


@FAST
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.text(max_size=3),
                 st.booleans()),
       st.one_of(st.integers(-5, 5), st.floats(), st.none(), st.booleans()))
def test_bad_stamp_or_seq_is_an_error_naming_it(t_s: object, seq: object) -> None:
    intr = Intrinsics(32, 24, 30.0, 30.0, 16.0, 12.0, 0.001)
    depth = np.zeros((24, 32), np.uint16)
    good_t = isinstance(t_s, float) and math.isfinite(t_s)
    good_seq = isinstance(seq, int) and not isinstance(seq, bool) and seq >= 0
    try:
        frame = DepthFrame.checked(depth, intr, t_s, seq)  # type: ignore[arg-type]
    except FrameError as err:
        assert not (good_t and good_seq)
        assert ("t_s" in str(err)) if not good_t else ("seq" in str(err))
        return
    assert good_t and good_seq and frame.t_s == t_s and frame.seq == seq


@FAST
@given(st.data())
def test_v4l2_buffers_decode_or_name_the_size(data: st.DataObject) -> None:
    """What OpenCV hands over for Z16: (H, W) uint16, (1, 2HW) or (H, 2W) bytes, or junk."""
    w, h = data.draw(SIDES), data.draw(SIDES)
    raw = data.draw(st.one_of(
        hnp.arrays(st.sampled_from([np.uint8, np.uint16]), st.sampled_from(
            [(h, w), (1, 2 * h * w), (h, 2 * w), (h * w * 2,), (h, w, 2), (h, w - 1), (0,)])),
        hnp.arrays(DTYPES, (h, w)), st.none(), st.just(b"\x00" * (2 * h * w))))
    try:
        depth = decode_z16(raw, w, h)
    except FrameError as err:
        assert "Z16 frame" in str(err)
        return
    assert depth.shape == (h, w) and depth.dtype == np.uint16 and depth.flags.c_contiguous
    intr = Intrinsics(w, h, 30.0, 30.0, w / 2, h / 2, 0.001)
    DepthFrame.checked(depth, intr, 0.0, 0)


# --- into the map -------------------------------------------------------------------------

CONFIG = default_config()
POSITION = (0.0, 0.0, -2.0)  # hovering 2 m up: the take-off ground filter is off


def pipeline(filters: FilterSettings | None = None) -> PerceptionPipeline:
    p = PerceptionPipeline(filters or filter_settings(CONFIG), map_settings(CONFIG),
                           camera_mount((0.1, 0.0, 0.0)), CONFIG.perception.pose_tolerance_s)
    for t_s in np.arange(0.9, 1.11, 0.02):
        p.add_pose(PoseSample(float(t_s), POSITION, 0.0, 0.0, 0.0))
    return p


FILTERS = st.builds(
    lambda median, decimation, flying: shipped_settings.filters(
        **(filter_settings(CONFIG).__dict__
           | {"median_ksize": median, "decimation": decimation, "flying_pixel_m": flying})),
    st.sampled_from([0, 3, 5]), st.sampled_from([1, 2, 4]), st.sampled_from([0.0, 0.1]))


@st.composite
def frames(draw: st.DrawFn) -> DepthFrame:
    intr = draw(intrinsics())
    depth = draw(contents((intr.height, intr.width)))
    return DepthFrame.checked(depth, intr, draw(st.floats(0.95, 1.05)), 0)


def occupied(p: PerceptionPipeline) -> np.ndarray:
    return p.map.occupied_centres()


def check_frame(p: PerceptionPipeline, frame: DepthFrame) -> None:
    """A checked frame goes in; occupied voxels only where a return lay within range."""
    outcome = p.process(frame)
    s = p.stats
    assert outcome.status in ("inserted", "empty")
    assert s.frames == 1 and s.inserted + s.empty == 1 and s.dropped_invalid == 0
    voxels = occupied(p)
    depth = frame.depth.astype(float) * frame.intrinsics.depth_scale_m
    in_range = (depth >= p.filters.min_depth_m) & (depth <= p.filters.max_depth_m)
    if not in_range.any():
        assert len(voxels) == 0, "a frame with no return in range marked voxels occupied"
        return
    # Obstacles only within max_depth_m of the camera (plus half a voxel diagonal).
    reach = p.filters.max_depth_m + p.filters.voxel_m
    assert np.all(np.linalg.norm(voxels - p.last_result.origin_world, axis=1) <= reach)


@SLOW
@given(frames(), FILTERS)
def test_any_checked_frame_goes_into_the_map(frame: DepthFrame, filters: FilterSettings) -> None:
    check_frame(pipeline(filters), frame)


@SLOW
@given(intrinsics(), FILTERS, st.sampled_from(["zero", "max"]))
def test_no_return_and_beyond_range_mark_nothing_occupied(intr: Intrinsics,
                                                          filters: FilterSettings,
                                                          fill: str) -> None:
    """0 is no return, and 65535 units lies beyond max_depth_m (6.5 m and more at the scales
    drawn): neither is an obstacle, though the far one may carve free space."""
    value = 0 if fill == "zero" else U16_MAX
    assert value * intr.depth_scale_m == 0 or value * intr.depth_scale_m > filters.max_depth_m
    p = pipeline(filters)
    depth = np.full((intr.height, intr.width), value, np.uint16)
    outcome = p.process(DepthFrame.checked(depth, intr, 1.0, 0))
    assert outcome.status == "empty" if fill == "zero" else \
        outcome.status in ("empty", "inserted")  # free rays to the range, or nothing
    assert outcome.points == 0 and len(p.last_result.points_world) == 0
    assert len(occupied(p)) == 0


@SLOW
@given(st.data())
def test_unchecked_frames_are_dropped_and_counted(data: st.DataObject) -> None:
    """A frame built without `checked` (dataclass constructor) must not crash the worker."""
    intr = data.draw(intrinsics())
    depth, defects = data.draw(arrays(intr))
    p = pipeline()
    frame = DepthFrame(depth, intr, 1.0, 0)  # type: ignore[arg-type]
    outcome = p.process(frame)
    if defects:
        assert outcome.status == "invalid" and p.stats.dropped_invalid == 1
        assert any(MESSAGE[d] in p.stats.last_invalid for d in defects)
        assert len(occupied(p)) == 0
    else:
        assert outcome.status in ("inserted", "empty")


# --- regressions found by the properties above ------------------------------------------


@pytest.mark.parametrize("size", [(67, 45), (90, 61), (101, 71)])
@pytest.mark.parametrize("decimation", [2, 4])
def test_no_depth_patch_in_a_frame_not_a_multiple_of_the_decimation(
        size: tuple[int, int], decimation: int) -> None:
    """The no-return mask was cut with [::k] to ceil(n / k) pixels while the ray table had
    floor(n / k): IndexError deep in numpy for any all-black patch in such a frame."""
    w, h = size
    filters = replace(filter_settings(CONFIG), decimation=decimation)
    p = pipeline(filters)
    depth = np.full((h, w), 2000, np.uint16)
    depth[:, : 3 * w // 4] = 0  # most of the image sees nothing (sky)
    outcome = p.process(DepthFrame.checked(depth, Intrinsics(w, h, 300.0, 300.0, w / 2,
                                                             h / 2, 0.001), 1.0, 0))
    assert outcome.status == "inserted"
    assert len(p.last_result.no_return_world)


@pytest.mark.parametrize("size", [(1, 1), (3, 1), (2, 3), (15, 16)])
def test_frames_too_small_for_the_filters_are_refused(size: tuple[int, int]) -> None:
    """A 1x1 frame crashed inside OpenCV (taken for a scalar), 3x1 in its erode."""
    w, h = size
    with pytest.raises(FrameError, match="intrinsics.(width|height) must be an integer >= 16"):
        DepthFrame.checked(np.zeros((h, w), np.uint16),
                           Intrinsics(w, h, 10.0, 10.0, 0.5, 0.5, 0.001), 0.0, 0)


def test_unchecked_float_frame_is_counted_not_raised() -> None:
    p = pipeline()
    intr = Intrinsics(32, 24, 30.0, 30.0, 16.0, 12.0, 0.001)
    outcome = p.process(DepthFrame(np.ones((24, 32), np.float32), intr, 1.0, 0))
    assert outcome.status == "invalid"
    assert p.stats.dropped_invalid == 1 and "uint16" in p.stats.last_invalid
