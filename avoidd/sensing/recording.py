"""A recording folder: depth frames and the MAVLink traffic of a flight, on our clock.

Layout (what `avoidd record` writes and ReplaySource reads):
- frames/NNNNNNNN.png: each depth frame as a 16-bit PNG (lossless, in device units);
- frames.jsonl: one JSON object per frame, in order: file, seq, t_s, intrinsics;
- mavlink.tlog: pymavlink's telemetry log: per MAVLink message, 8 bytes big-endian
  microseconds (our clock) then the raw message, so mavlogdump/MAVExplorer read it.
Each line and message is flushed as it is written: a recording cut short by a crash or a
power loss is readable up to its last complete frame.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import cv2

from avoidd.errors import AvoiddError
from avoidd.sensing.frame import DepthFrame

__all__ = ["FRAMES_DIR", "FRAMES_INDEX", "TLOG", "Recorder", "RecordingError", "read_tlog"]

FRAMES_DIR = "frames"
FRAMES_INDEX = "frames.jsonl"
TLOG = "mavlink.tlog"

_TIMESTAMP = struct.Struct(">Q")
_V1, _V2 = 0xFE, 0xFD
_V2_SIGNED = 0x01  # MAVLink 2 incompat_flags: MAVLINK_IFLAG_SIGNED, 13-byte signature follows


class RecordingError(AvoiddError):
    """A recording folder cannot be written or read."""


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


class Recorder:
    """Writes a recording folder; `add_frame` and `add_mavlink` may be interleaved freely."""

    def __init__(self, folder: str | Path, png_compression: int = 1) -> None:
        self.folder = Path(folder)
        if (self.folder / FRAMES_INDEX).exists():
            raise RecordingError(f"{self.folder} already holds a recording")
        # Both files stay open for the recorder's life; the stack closes whichever opened.
        self._files = ExitStack()
        try:
            (self.folder / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
            index = open(self.folder / FRAMES_INDEX, "w", encoding="utf-8")  # noqa: SIM115
            self._index: IO[str] = self._files.enter_context(index)
            tlog = open(self.folder / TLOG, "wb")  # noqa: SIM115
            self._tlog: IO[bytes] = self._files.enter_context(tlog)
        except OSError as err:
            self._files.close()
            raise RecordingError(f"cannot create a recording in {self.folder}: {err}") from err
        # PNG level 1: frames are written at camera rate; higher levels cost time for little.
        self._png_params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression]
        self._splitter = _MavlinkSplitter()
        self.frames = 0
        self.messages = 0

    def add_frame(self, frame: DepthFrame) -> None:
        name = f"{FRAMES_DIR}/{self.frames:08d}.png"
        if not cv2.imwrite(str(self.folder / name), frame.depth, self._png_params):
            raise RecordingError(f"cannot write {self.folder / name}")
        line: dict[str, Any] = {"file": name, "seq": frame.seq, "t_s": frame.t_s,
                                "intrinsics": frame.intrinsics.as_dict()}
        self._index.write(json.dumps(line) + "\n")
        self._index.flush()
        self.frames += 1

    def add_mavlink(self, data: bytes, t_s: float) -> None:
        """Log bytes received at `t_s` (our clock); a frame split across calls is kept whole."""
        stamp = _TIMESTAMP.pack(max(0, round(t_s * 1e6)))
        for message in self._splitter.feed(data):
            self._tlog.write(stamp + message)
            self.messages += 1
        self._tlog.flush()

    def close(self) -> None:
        self._files.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_tlog(folder: str | Path) -> Iterator[tuple[float, bytes]]:
    """(t_s, raw MAVLink frame) for each message in a recording's tlog (or a .tlog file).

    A truncated final message is ignored; a message that does not start with a MAVLink magic
    means the file is not a tlog (or is corrupt) and raises RecordingError.
    """
    path = Path(folder)
    if path.is_dir():
        path = path / TLOG
    try:
        data = path.read_bytes()
    except OSError as err:
        raise RecordingError(f"cannot read {path}: {err}") from err
    pos = 0
    while pos + _TIMESTAMP.size < len(data):
        (t_us,) = _TIMESTAMP.unpack_from(data, pos)
        start = pos + _TIMESTAMP.size
        if data[start] not in (_V1, _V2):
            raise RecordingError(f"{path}: no MAVLink frame at byte {start}")
        length = _mavlink_frame_length(data, start)
        if length is None or start + length > len(data):
            return
        yield t_us / 1e6, data[start:start + length]
        pos = start + length
