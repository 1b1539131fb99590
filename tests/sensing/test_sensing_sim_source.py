import math
import socket
import tempfile
from pathlib import Path

import numpy as np
import pytest
from sensing_helpers import SMALL, random_depth

from avoidd.sensing.sim_source import SimDepthSource, boot_us_mapper
from avoidd.sensing.source import Backoff
from avoidd.sensing.wire import FrameHeader, pack_frame


def _message(seq, depth=None, t_us=None, fx=SMALL.fx):
    depth = random_depth(seed=seq) if depth is None else depth
    header = FrameHeader(seq, 1_000_000 + seq * 33_000 if t_us is None else t_us,
                         SMALL.width, SMALL.height, fx, SMALL.fy, SMALL.cx, SMALL.cy,
                         SMALL.depth_scale_m)
    return pack_frame(header, depth)


class Server:
    """The simulator's end: listen on a UNIX socket, accept one client, send bytes."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.listener.bind(str(path))
        self.listener.listen(1)
        self.listener.settimeout(5.0)
        self.conn: socket.socket | None = None

    def accept(self) -> socket.socket:
        self.conn, _ = self.listener.accept()
        return self.conn

    def send(self, data: bytes) -> None:
        assert self.conn is not None
        self.conn.sendall(data)

    def stop(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.listener.close()
        self.path.unlink(missing_ok=True)


@pytest.fixture
def sock_path():
    # A short directory: UNIX socket paths are limited to ~108 bytes.
    with tempfile.TemporaryDirectory(dir="/tmp", prefix="avs") as folder:
        yield Path(folder) / "cam.sock"


@pytest.fixture
def server(sock_path):
    srv = Server(sock_path)
    yield srv
    srv.stop()


def _client(path, to_local=None):
    return SimDepthSource(path, to_local, backoff=Backoff(0.01, 0.05))


def _read(source, tries=50, timeout_s=0.1):
    for _ in range(tries):
        frame = source.read(timeout_s)
        if frame is not None:
            return frame
    return None


def test_frames_decoded_and_placed_with_the_time_mapping(server):
    source = _client(server.path, to_local=lambda t_us: t_us / 1e6 + 500.0)
    source.open()
    server.accept()
    depth = random_depth(seed=3)
    server.send(_message(1, depth))
    frame = _read(source)
    assert frame is not None and np.array_equal(frame.depth, depth)
    assert frame.seq == 1 and frame.intrinsics == SMALL
    assert frame.t_s == pytest.approx(1.033 + 500.0)
    assert source.stats.unsynced == 0
    source.close()


def test_without_a_mapping_frames_carry_arrival_time_and_are_counted(server):
    source = _client(server.path, to_local=lambda t_us: None)
    source.open()
    server.accept()
    server.send(_message(1) + _message(2))
    frames = [_read(source), _read(source)]
    assert all(f is not None for f in frames)
    assert source.stats.unsynced == 2
    assert abs(frames[0].t_s - __import__("time").monotonic()) < 5.0
    source.close()


def test_timesync_mapper_converts_microseconds_to_milliseconds():
    class Sync:
        def to_local(self, time_boot_ms):
            return time_boot_ms / 1000.0 + 10.0

    assert boot_us_mapper(Sync())(2_500_000) == pytest.approx(12.5)


def test_a_frame_split_across_reads_is_reassembled(server):
    source = _client(server.path)
    source.open()
    server.accept()
    data = _message(5)
    server.send(data[:20])
    assert source.read(0.05) is None  # half a header: wait, do not lose step
    server.send(data[20:300])
    assert source.read(0.05) is None
    server.send(data[300:])
    frame = _read(source)
    assert frame is not None and frame.seq == 5
    assert source.stats.resyncs == 0 and source.stats.errors == 0
    source.close()


def test_reconnects_after_the_simulator_restarts(sock_path):
    server = Server(sock_path)
    source = _client(sock_path)
    source.open()
    server.accept()
    server.send(_message(1))
    assert _read(source) is not None
    server.stop()
    assert source.read(0.1) is None  # connection closed; the server is gone
    server = Server(sock_path)
    try:
        assert source.read(0.3) is None  # reconnects, nothing sent yet
        server.accept()
        server.send(_message(1))  # seq restarts with the simulator: not a gap
        frame = _read(source)
        assert frame is not None and frame.seq == 1
        assert source.stats.reconnects == 1 and source.stats.dropped == 0
    finally:
        source.close()
        server.stop()


def test_garbage_on_the_stream_is_skipped_and_counted(server):
    source = _client(server.path)
    source.open()
    server.accept()
    garbage = bytes(range(256)) * 3 + b"AVD"  # not a header; ends like a partial magic
    server.send(_message(1) + garbage + _message(2) + b"\x00" * 7 + _message(3))
    seqs = [_read(source).seq for _ in range(3)]
    assert seqs == [1, 2, 3]
    assert source.stats.resyncs == 2 and source.stats.reconnects == 0
    source.close()


def test_endless_garbage_makes_the_client_reconnect(server):
    source = SimDepthSource(server.path, backoff=Backoff(0.01, 0.05), max_skip_bytes=50_000)
    source.open()
    server.accept()
    server.send(b"\x55" * 20_000)
    source.read(0.05)
    # Not yet past the skip limit: still realigning on the same connection.
    assert source.stats.resyncs == 1 and source.stats.reconnects == 0
    server.send(b"\x55" * 40_000)
    source.read(0.05)
    server.conn.close()
    server.accept()
    server.send(_message(9))
    frame = _read(source)
    assert frame is not None and frame.seq == 9
    assert source.stats.reconnects == 1
    source.close()


def test_gaps_in_seq_and_bad_intrinsics_are_counted_as_dropped(server):
    source = _client(server.path)
    source.open()
    server.accept()
    server.send(_message(1) + _message(4) + _message(5, fx=math.nan) + _message(6))
    seqs = [_read(source).seq for _ in range(3)]
    assert seqs == [1, 4, 6]
    assert source.stats.dropped == 3  # seq 2 and 3 never came; seq 5 had NaN fx
    source.close()


def test_no_simulator_yet_is_not_an_error_at_open(sock_path):
    source = _client(sock_path)
    source.open()
    assert source.read(0.05) is None
    assert source.stats.errors >= 1
    server = Server(sock_path)
    try:
        assert source.read(0.2) is None
        server.accept()
        server.send(_message(1))
        assert _read(source) is not None
        assert source.stats.reconnects == 0  # the first connection is not a reconnect
    finally:
        source.close()
        server.stop()
