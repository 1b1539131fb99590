import json

import cv2
import numpy as np
import pytest
from sensing_helpers import SMALL, FakeClock, random_depth

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.sensing.frame import DepthFrame, Intrinsics
from avoidd.sensing.recording import Recorder, RecordingError, read_tlog
from avoidd.sensing.replay_source import PngFolderSource, ReplaySource


def _frames(n=5):
    other = Intrinsics(32, 24, 31.5, 29.25, 15.5, 11.5, 0.00025)
    return [DepthFrame.checked(random_depth(seed=i), SMALL if i % 2 else other,
                               1000.0 + i / 30 + 1e-7 * i, 10 + i) for i in range(n)]


def _messages():
    codec = Codec(1, 1)
    hb = mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)
    att = mavlink.MAVLink_attitude_message(1234, 0.1, -0.2, 1.5, 0.0, 0.0, 0.01)
    return [codec.encode(hb), codec.encode(att), codec.encode(hb)]


def _drain(source):
    out = []
    while (frame := source.read(0.0)) is not None:
        out.append(frame)
    return out


def test_recording_replays_byte_identical(tmp_path):
    frames = _frames()
    with Recorder(tmp_path / "rec") as rec:
        for frame in frames:
            rec.add_frame(frame)
    for _ in range(2):  # deterministic: the same folder gives the same frames every time
        source = ReplaySource(tmp_path / "rec")
        source.open()
        replayed = _drain(source)
        assert len(replayed) == len(frames) and source.finished
        for a, b in zip(frames, replayed):
            assert b.depth.dtype == np.uint16 and b.depth.tobytes() == a.depth.tobytes()
            assert (b.t_s, b.seq, b.intrinsics) == (a.t_s, a.seq, a.intrinsics)
    assert sorted(p.name for p in (tmp_path / "rec" / "frames").iterdir()) == [
        f"{i:08d}.png" for i in range(5)]


def test_recorder_refuses_to_overwrite(tmp_path):
    Recorder(tmp_path).close()
    with pytest.raises(RecordingError):
        Recorder(tmp_path)


def test_frames_past_the_cap_are_not_kept_and_the_rest_replays(tmp_path):
    frames = _frames(6)
    with Recorder(tmp_path, max_frame_bytes=1) as rec:  # the first frame passes any cap
        for frame in frames:
            rec.add_frame(frame)
            rec.add_mavlink(_messages()[0], frame.t_s, sent=True)
    assert rec.frames == 1 and rec.frames_cut_s == frames[1].t_s
    source = ReplaySource(tmp_path)
    source.open()
    assert [f.seq for f in _drain(source)] == [frames[0].seq]
    assert len(list(read_tlog(tmp_path, sent=True))) == 6  # MAVLink is kept throughout


def test_a_recording_cut_short_still_replays(tmp_path):
    with Recorder(tmp_path) as rec:
        for frame in _frames(3):
            rec.add_frame(frame)
    index = tmp_path / "frames.jsonl"
    index.write_text(index.read_text()[:-25])  # the last line half written
    (tmp_path / "frames" / "00000001.png").write_bytes(b"not a png")
    source = ReplaySource(tmp_path)
    source.open()
    frames = _drain(source)
    assert [f.seq for f in frames] == [10]
    assert source.stats.dropped == 1 and source.stats.errors == 1


def test_realtime_replay_is_paced_by_recorded_times(tmp_path):
    with Recorder(tmp_path) as rec:
        for frame in _frames(3):
            rec.add_frame(frame)
    clock = FakeClock(0.0)
    source = ReplaySource(tmp_path, realtime=True, clock=clock.now, sleep=clock.sleep)
    source.open()
    assert source.read(1.0).seq == 10
    assert clock.now() == 0.0
    assert source.read(0.01) is None  # the next frame is 33 ms away
    frame = source.read(1.0)
    assert frame.seq == 11 and clock.now() == pytest.approx(1 / 30 + 1e-7)
    assert frame.t_s == pytest.approx(1000.0 + 1 / 30 + 1e-7)  # the recorded time, not ours


def test_tlog_round_trip_and_pymavlink_reads_it(tmp_path):
    from pymavlink import mavutil

    hb, att, hb2 = _messages()
    with Recorder(tmp_path) as rec:
        rec.add_mavlink(hb + att[:5], 10.25)  # a datagram ending mid-message
        rec.add_mavlink(att[5:] + b"\x00\x01" + hb2, 10.5)  # ... with junk between messages
        assert rec.messages == 3
    assert list(read_tlog(tmp_path)) == [(10.25, hb), (10.5, att), (10.5, hb2)]
    log = mavutil.mavlogfile(str(tmp_path / "mavlink.tlog"))
    got = []
    while (msg := log.recv_msg()) is not None:
        got.append((msg.get_type(), round(msg._timestamp, 6)))
    assert got == [("HEARTBEAT", 10.25), ("ATTITUDE", 10.5), ("HEARTBEAT", 10.5)]


def test_truncated_tlog_ends_cleanly_and_garbage_raises(tmp_path):
    hb, att, _ = _messages()
    with Recorder(tmp_path) as rec:
        rec.add_mavlink(hb + att, 1.0)
    tlog = tmp_path / "mavlink.tlog"
    tlog.write_bytes(tlog.read_bytes()[:-3])
    assert [data for _, data in read_tlog(tmp_path)] == [hb]
    tlog.write_bytes(b"\x00" * 8 + b"hello world")
    with pytest.raises(RecordingError):
        list(read_tlog(tlog))


def test_frames_jsonl_lines_are_plain_json(tmp_path):
    with Recorder(tmp_path) as rec:
        rec.add_frame(_frames(1)[0])
    line = json.loads((tmp_path / "frames.jsonl").read_text().splitlines()[0])
    assert set(line) == {"file", "seq", "t_s", "intrinsics"}


def _png(path, depth):
    assert cv2.imwrite(str(path), depth)


def test_png_folder_with_timestamps_csv(tmp_path):
    depths = [random_depth(seed=i) for i in range(3)]
    for i, depth in enumerate(depths):
        _png(tmp_path / f"img{i}.png", depth)
    (tmp_path / "timestamps.csv").write_text("file,t_s\nimg2.png,3.5\nimg0.png,1.5\n"
                                             "img1.png,2.5\n")
    source = PngFolderSource(tmp_path, SMALL)
    source.open()
    frames = _drain(source)
    assert [f.t_s for f in frames] == [1.5, 2.5, 3.5]
    assert [f.seq for f in frames] == [0, 1, 2]
    assert all(np.array_equal(f.depth, d) for f, d in zip(frames, depths))


def test_png_folder_timed_by_file_names(tmp_path):
    for t in ("12.000", "10.5", "11.25"):
        _png(tmp_path / f"{t}.png", random_depth())
    _png(tmp_path / "13.0.png", np.zeros((24, 32), np.uint8))  # 8-bit: not a depth image
    source = PngFolderSource(tmp_path, SMALL)
    source.open()
    frames = _drain(source)
    assert [f.t_s for f in frames] == [10.5, 11.25, 12.0]
    assert source.stats.dropped == 1


def test_png_folder_without_times_is_a_configuration_error(tmp_path):
    _png(tmp_path / "frame.png", random_depth())
    from avoidd.sensing.frame import FrameError

    with pytest.raises(FrameError, match="frame.png"):
        PngFolderSource(tmp_path, SMALL).open()


def test_restamped_replay_carries_our_clock_for_a_live_worker(tmp_path):
    with Recorder(tmp_path) as rec:
        for frame in _frames(2):
            rec.add_frame(frame)
    clock = FakeClock(5.0)
    source = ReplaySource(tmp_path, realtime=True, restamp=True, clock=clock.now,
                          sleep=clock.sleep)
    source.open()
    assert source.read(1.0).t_s == 5.0
    assert source.read(1.0).t_s == pytest.approx(5.0 + 1 / 30 + 1e-7)  # paced as recorded
    with pytest.raises(ValueError):
        ReplaySource(tmp_path, restamp=True)


def test_background_tlog_writer_stops_with_one_error_when_its_file_goes(tmp_path, caplog,
                                                                        monkeypatch):
    import shutil
    import time

    from avoidd.sensing import recording

    monkeypatch.setattr(recording, "_DELETED_CHECK_S", 0.0)
    hb, att, _ = _messages()
    writer = recording.BackgroundTlogWriter(tmp_path / "rec")
    writer.add(hb, 1.0)
    end = time.monotonic() + 5
    while writer.messages < 1 and time.monotonic() < end:
        time.sleep(0.01)
    assert list(read_tlog(tmp_path / "rec")) == [(1.0, hb)]
    shutil.rmtree(tmp_path / "rec")
    while not writer.failed and time.monotonic() < end:
        writer.add(att, 2.0)
        time.sleep(0.01)
    writer.add(att, 3.0)  # after the error: ignored, never raises
    writer.close()
    errors = [r for r in caplog.records if r.levelname == "ERROR"]
    assert writer.failed and len(errors) == 1 and "deleted" in errors[0].getMessage()


def test_the_tlog_half_refuses_a_folder_with_frames_in_it(tmp_path):
    from avoidd.sensing.recording import FrameWriter, TlogWriter

    FrameWriter(tmp_path).close()  # e.g. a recording whose tlog was deleted
    with pytest.raises(RecordingError, match="already holds"):
        TlogWriter(tmp_path)
