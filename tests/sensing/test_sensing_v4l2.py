import cv2
import numpy as np
import pytest
from sensing_helpers import SMALL, FakeClock, random_depth

from avoidd.sensing.frame import FrameError
from avoidd.sensing.source import Backoff
from avoidd.sensing.v4l2_source import Z16, V4l2DepthSource, decode_z16

W, H = SMALL.width, SMALL.height


def _forms(depth):
    raw = depth.astype("<u2").tobytes()
    as_bytes = np.frombuffer(raw, np.uint8)
    return {
        "(1, N) uint8": as_bytes.reshape(1, -1),
        "(N, 1) uint8": as_bytes.reshape(-1, 1),
        "(N,) uint8": as_bytes.copy(),
        "(H, W, 2) uint8": as_bytes.reshape(H, W, 2),
        "(H, W) uint16": depth.copy(),
        "(1, W*H) uint16": depth.reshape(1, -1),
        "(H, W) uint16 non-contiguous": np.asfortranarray(depth),
    }


@pytest.mark.parametrize("form", list(_forms(random_depth()).keys()))
def test_decode_z16_every_buffer_form(form):
    depth = random_depth()
    out = decode_z16(_forms(depth)[form], W, H)
    assert out.dtype == np.uint16 and out.shape == (H, W) and out.flags.c_contiguous
    assert np.array_equal(out, depth)


def test_decode_z16_is_little_endian():
    raw = np.array([[0x34, 0x12, 0xFF, 0x00]], np.uint8)
    assert decode_z16(raw, 2, 1).tolist() == [[0x1234, 0x00FF]]


@pytest.mark.parametrize("raw", [
    np.zeros((1, W * H * 2 - 2), np.uint8),
    np.zeros((H, W, 3), np.uint8),
    np.zeros((H, W), np.uint8),
    np.zeros((H, W), np.float32),
    None,
    b"\x00" * (W * H * 2),
])
def test_decode_z16_rejects_wrong_size_or_type(raw):
    with pytest.raises(FrameError):
        decode_z16(raw, W, H)


class FakeCapture:
    """A cv2.VideoCapture stand-in: a script of frames (None = a failed read)."""

    def __init__(self, script=(), opened=True, fourcc=Z16, size=(W, H)):
        self.script = list(script)
        self.opened = opened
        self.props = {cv2.CAP_PROP_FOURCC: fourcc, cv2.CAP_PROP_FRAME_WIDTH: size[0],
                      cv2.CAP_PROP_FRAME_HEIGHT: size[1]}
        self.locked = {cv2.CAP_PROP_FOURCC} if fourcc != Z16 else set()
        self.released = False
        self.sets = []

    def isOpened(self):  # noqa: N802
        return self.opened

    def set(self, prop, value):
        self.sets.append((prop, value))
        if prop not in self.locked:
            self.props[prop] = value
        return prop not in self.locked

    def get(self, prop):
        return float(self.props.get(prop, 0))

    def read(self):
        if not self.script:
            return False, None
        item = self.script.pop(0)
        return (item is not None), item

    def release(self):
        self.released = True


def _source(captures, clock, fps=30, latency_s=0.0, **kwargs):
    queue = list(captures)
    made = []

    def factory(device):
        cap = queue.pop(0) if queue else FakeCapture(opened=False)
        made.append(cap)
        return cap

    source = V4l2DepthSource("/dev/fake", SMALL, fps, latency_s, capture_factory=factory,
                             clock=clock.now, sleep=clock.sleep, backoff=Backoff(0.1, 1.0),
                             **kwargs)
    return source, made


def _raw(depth):
    return np.frombuffer(depth.astype("<u2").tobytes(), np.uint8).reshape(1, -1)


def test_configures_raw_z16_and_stamps_with_latency():
    clock = FakeClock(50.0)
    depth = random_depth()
    source, made = _source([FakeCapture([_raw(depth)])], clock, latency_s=0.03)
    source.open()
    frame = source.read(1.0)
    assert frame is not None and np.array_equal(frame.depth, depth)
    assert frame.t_s == pytest.approx(50.0 - 0.03)
    sets = dict(made[0].sets)
    assert sets[cv2.CAP_PROP_FOURCC] == Z16 and sets[cv2.CAP_PROP_CONVERT_RGB] == 0
    assert (sets[cv2.CAP_PROP_FRAME_WIDTH], sets[cv2.CAP_PROP_FRAME_HEIGHT]) == (W, H)
    props = [prop for prop, _ in made[0].sets]
    assert props.index(cv2.CAP_PROP_FOURCC) < props.index(cv2.CAP_PROP_FRAME_WIDTH)


def test_survives_unplug_and_replug():
    clock = FakeClock()
    a, b = random_depth(seed=1), random_depth(seed=2)
    plugged = FakeCapture([_raw(a), _raw(a), None])
    replugged = FakeCapture([_raw(b)])
    source, made = _source([plugged, FakeCapture(opened=False), FakeCapture(opened=False),
                            replugged], clock)
    source.open()
    assert source.read(0.5) is not None and source.read(0.5) is not None
    assert source.read(0.05) is None  # the read fails: released, backing off
    assert plugged.released
    frame = None
    for _ in range(20):
        frame = source.read(0.5)
        if frame is not None:
            break
    assert frame is not None and np.array_equal(frame.depth, b)
    assert frame.seq == 2
    assert source.stats.frames == 3 and source.stats.reconnects == 1
    assert source.stats.errors == 3  # the failed read and two failed reopens
    assert all(cap.released for cap in made[1:3])
    assert clock.slept and max(clock.slept) <= 1.0


def test_read_returns_within_timeout_while_unplugged():
    clock = FakeClock()
    source, _ = _source([], clock)
    source.open()  # a missing device is not a configuration error
    start = clock.now()
    for _ in range(5):
        assert source.read(0.25) is None
    assert clock.now() - start == pytest.approx(1.25)
    assert source.stats.errors >= 2


def test_wrong_node_is_a_configuration_error_at_open():
    clock = FakeClock()
    yuyv = cv2.VideoWriter_fourcc(*"YUYV")
    source, made = _source([FakeCapture(fourcc=yuyv)], clock)
    with pytest.raises(FrameError, match="YUYV"):
        source.open()
    assert made[0].released


def test_undecodable_frame_is_dropped_not_raised():
    clock = FakeClock()
    good = random_depth()
    source, _ = _source([FakeCapture([np.zeros((1, 10), np.uint8), _raw(good)])], clock)
    source.open()
    frame = source.read(1.0)
    assert frame is not None and np.array_equal(frame.depth, good)
    assert source.stats.dropped == 1 and source.stats.reconnects == 0


def test_bad_configuration_raises_at_open():
    clock = FakeClock()
    source, _ = _source([FakeCapture()], clock, latency_s=-0.1)
    with pytest.raises(FrameError, match="latency"):
        source.open()


def test_an_unexpected_exception_is_counted_and_survived():
    clock = FakeClock()

    class Exploding(FakeCapture):
        def read(self):
            raise RuntimeError("driver bug")

    good = random_depth()
    source, _ = _source([Exploding(), FakeCapture([_raw(good)])], clock)
    source.open()
    assert source.read(0.05) is None
    frame = None
    for _ in range(10):
        frame = source.read(0.5)
        if frame is not None:
            break
    assert frame is not None and source.stats.reconnects == 1 and source.stats.errors == 1
