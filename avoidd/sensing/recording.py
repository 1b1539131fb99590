"""A recording folder: depth frames and the MAVLink traffic of a flight, on our clock.

Layout (what `avoidd record` writes and ReplaySource reads):
- frames/NNNNNNNN.png: each depth frame as a 16-bit PNG (lossless, in device units);
- frames.jsonl: one JSON object per frame, in order: file, seq, t_s, intrinsics;
- mavlink.tlog: pymavlink's telemetry log: per MAVLink message, 8 bytes big-endian
  microseconds since 1970 (wall clock) then the raw message, so mavlogdump, MAVExplorer and
  Mission Planner read it and show the flight's date. It holds both directions: what avoidd
  received and what it sent (setpoints, STATUSTEXT, OBSTACLE_DISTANCE, HEARTBEAT);
- mavlink.json: how to read the tlog back on our clock (`clock_to_wall_s`, wall time minus
  our clock's) and our own component id, which marks what avoidd sent.
Each line and message is flushed as it is written: a recording cut short by a crash or a
power loss is readable up to its last complete frame.

Two processes write one folder, each only its own files: the MAVLink process the tlog
(TlogWriter, behind a thread in the daemon), the perception process the frames (FrameWriter).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import cv2

from avoidd.errors import AvoiddError
from avoidd.sensing.frame import DepthFrame

__all__ = ["FRAMES_DIR", "FRAMES_INDEX", "TLOG", "TLOG_INFO", "BackgroundTlogWriter",
           "FrameWriter", "Recorder", "RecordingError", "TlogFile", "TlogWriter", "read_tlog",
           "source_of"]

log = logging.getLogger(__name__)

FRAMES_DIR = "frames"
FRAMES_INDEX = "frames.jsonl"
TLOG = "mavlink.tlog"
TLOG_INFO = "mavlink.json"

_TIMESTAMP = struct.Struct(">Q")
_V1, _V2 = 0xFE, 0xFD
_V2_SIGNED = 0x01  # MAVLink 2 incompat_flags: MAVLINK_IFLAG_SIGNED, 13-byte signature follows
_DELETED_CHECK_S = 0.5


class RecordingError(AvoiddError):
    """A recording folder cannot be written or read."""


def source_of(frame: bytes) -> tuple[int, int]:
    """(system id, component id) in a whole MAVLink 1 or 2 frame's header."""
    return (frame[3], frame[4]) if frame[0] == _V1 else (frame[5], frame[6])


def _mavlink_frame_length(buf: bytes | bytearray, start: int) -> int | None:
    """Length of the MAVLink frame starting at buf[start], or None if its header is cut."""
    magic = buf[start]
    if magic == _V1:
        return buf[start + 1] + 8 if len(buf) - start >= 2 else None
    if len(buf) - start < 3:
        return None
    signed = buf[start + 2] & _V2_SIGNED
    return buf[start + 1] + 12 + (13 if signed else 0)


class _MavlinkSplitter:
    """Cuts a byte stream into whole MAVLink frames (a tlog needs one timestamp per frame).

    Only framing is checked, not CRCs (those need each message's CRC_EXTRA); bytes that
    cannot start a frame are skipped and counted.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buf += data
        out: list[bytes] = []
        pos = 0
        buf = self._buf
        while pos < len(buf):
            if buf[pos] not in (_V1, _V2):
                pos += 1
                self.skipped_bytes += 1
                continue
            length = _mavlink_frame_length(buf, pos)
            if length is None or pos + length > len(buf):
                break
            out.append(bytes(buf[pos:pos + length]))
            pos += length
        del buf[:pos]
        return out


class FrameWriter:
    """frames/ and frames.jsonl: the perception process's half of a recording."""

    def __init__(self, folder: str | Path, png_compression: int = 1) -> None:
        self.folder = Path(folder)
        try:
            (self.folder / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
            self._index: IO[str] = open(  # noqa: SIM115 - open for the writer's life
                self.folder / FRAMES_INDEX, "x", encoding="utf-8")
        except FileExistsError as err:
            raise RecordingError(f"{self.folder} already holds a recording") from err
        except OSError as err:
            raise RecordingError(f"cannot create a recording in {self.folder}: {err}") from err
        # PNG level 1: frames are written at camera rate; higher levels cost time for little.
        self._png_params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression]
        self.frames = 0
        self.bytes = 0  # the frames' PNGs

    def add(self, frame: DepthFrame) -> None:
        name = f"{FRAMES_DIR}/{self.frames:08d}.png"
        if not cv2.imwrite(str(self.folder / name), frame.depth, self._png_params):
            raise RecordingError(f"cannot write {self.folder / name}")
        line: dict[str, Any] = {"file": name, "seq": frame.seq, "t_s": frame.t_s,
                                "intrinsics": frame.intrinsics.as_dict()}
        self._index.write(json.dumps(line) + "\n")
        self._index.flush()
        self.frames += 1
        with contextlib.suppress(OSError):
            self.bytes += (self.folder / name).stat().st_size

    def close(self) -> None:
        self._index.close()


class TlogFile:
    """One tlog file, both directions, stamped with wall-clock microseconds: what `avoidd
    record` writes into its folder and what the service writes per flight (flight_logs).

    `clock_to_wall_s` turns our clock's times into the tlog's wall-clock stamps (default:
    our clock is the wall clock). The file must not exist yet (FileExistsError)."""

    def __init__(self, path: str | Path, clock_to_wall_s: float = 0.0) -> None:
        self.path = Path(path)
        self._file: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 - open for its life
        self.clock_to_wall_s = clock_to_wall_s
        # One per direction: a frame cut across two received chunks must not swallow a sent one.
        self._splitters = {False: _MavlinkSplitter(), True: _MavlinkSplitter()}
        self.messages = 0
        self.bytes = 0

    def add(self, data: bytes, t_s: float, sent: bool = False) -> None:
        """Log bytes received (or, with `sent`, sent) at `t_s` on our clock; a frame split
        across calls is kept whole."""
        stamp = _TIMESTAMP.pack(max(0, round((t_s + self.clock_to_wall_s) * 1e6)))
        for message in self._splitters[sent].feed(data):
            self._file.write(stamp + message)
            self.messages += 1
            self.bytes += len(stamp) + len(message)
        self._file.flush()

    @property
    def deleted(self) -> bool:
        """The file was unlinked (its folder removed): writes still succeed, into nothing."""
        return os.fstat(self._file.fileno()).st_nlink == 0

    def close(self) -> None:
        self._file.close()


class TlogWriter(TlogFile):
    """mavlink.tlog: the MAVLink process's half of a recording. It is created first, so it
    is the one that refuses a folder already holding a recording; `own_component_id` (what
    avoidd sends as) goes into mavlink.json beside it."""

    def __init__(self, folder: str | Path, clock_to_wall_s: float = 0.0,
                 own_component_id: int | None = None) -> None:
        self.folder = Path(folder)
        if (self.folder / FRAMES_INDEX).exists():
            raise RecordingError(f"{self.folder} already holds a recording")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            super().__init__(self.folder / TLOG, clock_to_wall_s)
        except FileExistsError as err:
            raise RecordingError(f"{self.folder} already holds a recording") from err
        except OSError as err:
            raise RecordingError(f"cannot create a recording in {self.folder}: {err}") from err
        info = {"clock_to_wall_s": clock_to_wall_s, "own_component_id": own_component_id}
        try:
            (self.folder / TLOG_INFO).write_text(json.dumps(info) + "\n", encoding="utf-8")
        except OSError as err:
            self._file.close()
            raise RecordingError(f"cannot create a recording in {self.folder}: {err}") from err


class BackgroundTlogWriter:
    """The daemon's tlog: `add` only queues, because the MAVLink loop must never wait for a
    disk; a thread writes. The first error is logged and ends the recording, never the
    flight. Raises RecordingError at construction, before anything flies."""

    def __init__(self, folder: str | Path | None = None, queue_limit: int = 4096,
                 clock_to_wall_s: float = 0.0, own_component_id: int | None = None,
                 *, writer: TlogFile | None = None) -> None:
        """A recording folder's tlog, or with `writer`, that tlog file (a flight log)."""
        if writer is None:
            if folder is None:
                raise TypeError("BackgroundTlogWriter needs a folder or a writer")
            writer = TlogWriter(folder, clock_to_wall_s, own_component_id)
        self._writer = writer
        self._queue: queue.Queue[tuple[bytes, float, bool] | None] = queue.Queue(queue_limit)
        self.dropped = 0  # chunks lost because the writer thread was behind
        self.failed = False
        self._thread = threading.Thread(target=self._run, name="avoidd-tlog", daemon=True)
        self._thread.start()

    @property
    def messages(self) -> int:
        return self._writer.messages

    @property
    def bytes(self) -> int:
        """Bytes written so far (by the thread: it may lag what was added)."""
        return self._writer.bytes

    def add(self, data: bytes, t_s: float, sent: bool = False) -> None:
        if self.failed or not data:
            return
        try:
            self._queue.put_nowait((data, t_s, sent))
        except queue.Full:
            self.dropped += 1

    def close(self, timeout_s: float = 2.0) -> None:
        """Let the thread write what is queued, for at most `timeout_s`."""
        with contextlib.suppress(queue.Full):  # full: the thread is dead or gets it later
            self._queue.put_nowait(None)
        self._thread.join(timeout_s)
        if self.dropped:
            log.warning("recording: %d MAVLink chunks dropped, the disk was too slow",
                        self.dropped)

    def _run(self) -> None:
        next_check = time.monotonic() + _DELETED_CHECK_S
        try:
            while (item := self._queue.get()) is not None:
                self._writer.add(*item)
                if time.monotonic() >= next_check:
                    next_check = time.monotonic() + _DELETED_CHECK_S
                    if self._writer.deleted:
                        raise RecordingError(f"{self._writer.path} was deleted")
        except Exception as err:  # whatever went wrong, only the recording may stop
            self.failed = True
            log.error("recording stopped, the flight goes on: %s", err)
        finally:
            with contextlib.suppress(OSError):
                self._writer.close()


class Recorder:
    """Both halves in one process (tests, tools); `add_frame` and `add_mavlink` may be
    interleaved freely. With `max_frame_bytes`, frames stop being kept once their PNGs
    pass it (`frames_cut_s` says from when); a replay maps the flight up to there."""

    def __init__(self, folder: str | Path, png_compression: int = 1,
                 clock_to_wall_s: float = 0.0, own_component_id: int | None = None,
                 max_frame_bytes: int | None = None) -> None:
        self.folder = Path(folder)
        self.max_frame_bytes = max_frame_bytes
        self.frames_cut_s: float | None = None
        self._tlog = TlogWriter(folder, clock_to_wall_s, own_component_id)
        try:
            self._frames = FrameWriter(folder, png_compression)
        except RecordingError:
            self._tlog.close()
            raise

    @property
    def frames(self) -> int:
        return self._frames.frames

    @property
    def messages(self) -> int:
        return self._tlog.messages

    def add_frame(self, frame: DepthFrame) -> None:
        if self.frames_cut_s is not None:
            return
        if self.max_frame_bytes is not None and self._frames.bytes >= self.max_frame_bytes:
            self.frames_cut_s = frame.t_s
            return
        self._frames.add(frame)

    def add_mavlink(self, data: bytes, t_s: float, sent: bool = False) -> None:
        self._tlog.add(data, t_s, sent)

    @property
    def bytes(self) -> int:
        """The tlog's bytes so far (the frames' are on disk, counted by the caller)."""
        return self._tlog.bytes

    def close(self) -> None:
        self._frames.close()
        self._tlog.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_tlog(folder: str | Path, sent: bool = False) -> Iterator[tuple[float, bytes]]:
    """(t_s on our clock, raw MAVLink frame) for each message avoidd received, as recorded
    in a recording's tlog (or a .tlog file); with `sent`, what it sent as well.

    A truncated final message is ignored; a message that does not start with a MAVLink magic
    means the file is not a tlog (or is corrupt) and raises RecordingError.
    """
    path = Path(folder)
    if path.is_dir():
        path = path / TLOG
    try:
        data = path.read_bytes()
        info_path = path.parent / TLOG_INFO
        info = json.loads(info_path.read_text("utf-8")) if info_path.exists() else {}
    except (OSError, ValueError) as err:
        raise RecordingError(f"cannot read {path}: {err}") from err
    offset_s = float(info.get("clock_to_wall_s", 0.0))
    own = None if sent else info.get("own_component_id")
    pos = 0
    while pos + _TIMESTAMP.size < len(data):
        (t_us,) = _TIMESTAMP.unpack_from(data, pos)
        start = pos + _TIMESTAMP.size
        if data[start] not in (_V1, _V2):
            raise RecordingError(f"{path}: no MAVLink frame at byte {start}")
        length = _mavlink_frame_length(data, start)
        if length is None or start + length > len(data):
            return
        frame = data[start:start + length]
        pos = start + length
        if own is None or source_of(frame)[1] != own:
            yield t_us / 1e6 - offset_s, frame
