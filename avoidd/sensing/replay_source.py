"""Depth sources that play files back: a recording folder, or a plain folder of 16-bit PNGs.

Replay is deterministic: the same folder gives the same frames, byte for byte, with the
recorded timestamps. By default frames come as fast as they are read (tests, benchmarks);
with `realtime=True` they are paced by their recorded times, starting at the first `read`,
and with `restamp=True` as well they carry their due time on `clock` instead of the recorded
one: the recording then stands in for a live camera (`camera.source: replay`).
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import cv2

from avoidd.sensing.frame import DepthFrame, FrameError, Intrinsics
from avoidd.sensing.recording import FRAMES_INDEX, RecordingError, read_tlog
from avoidd.sensing.source import Clock, Sleep, SourceStats

__all__ = ["PngFolderSource", "ReplaySource", "read_tlog"]

TIMESTAMPS_CSV = "timestamps.csv"


@dataclass(frozen=True)
class _Entry:
    path: Path
    t_s: float
    seq: int
    intrinsics: Intrinsics


class _FileSource:
    """Shared playback: entries in order, optional pacing, unreadable files counted."""

    def __init__(self, realtime: bool, clock: Clock, sleep: Sleep, restamp: bool = False) -> None:
        if restamp and not realtime:
            raise ValueError("restamp needs realtime: a due time exists only when paced")
        self.realtime = realtime
        self.restamp = restamp
        self.stats = SourceStats()
        self._clock = clock
        self._sleep = sleep
        self._entries: list[_Entry] = []
        self._next = 0
        self._start: tuple[float, float] | None = None  # (our clock, recorded t) at first read

    @property
    def finished(self) -> bool:
        return self._next >= len(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def read(self, timeout_s: float) -> DepthFrame | None:
        while not self.finished:
            entry = self._entries[self._next]
            if self.realtime and not self._wait_until_due(entry.t_s, timeout_s):
                return None
            self._next += 1
            frame = self._load(entry, self._due(entry.t_s) if self.restamp else entry.t_s)
            if frame is not None:
                self.stats.frames += 1
                return frame
        if self.realtime:
            self._sleep(max(0.0, timeout_s))
        return None

    def close(self) -> None:
        self._next = len(self._entries)

    def _due(self, t_s: float) -> float:
        assert self._start is not None
        return self._start[0] + (t_s - self._start[1])

    def _wait_until_due(self, t_s: float, timeout_s: float) -> bool:
        now = self._clock()
        if self._start is None:
            self._start = (now, t_s)
        due = self._due(t_s)
        if due - now > timeout_s:
            self._sleep(max(0.0, timeout_s))
            return False
        if due > now:
            self._sleep(due - now)
        return True

    def _load(self, entry: _Entry, t_s: float) -> DepthFrame | None:
        depth = cv2.imread(str(entry.path), cv2.IMREAD_UNCHANGED)
        try:
            if depth is None:
                raise FrameError(f"cannot read {entry.path}")
            return DepthFrame.checked(depth, entry.intrinsics, t_s, entry.seq)
        except FrameError:
            self.stats.errors += 1
            self.stats.dropped += 1
            return None


class ReplaySource(_FileSource):
    """The frames of a recording folder (see recording.py), in order, as recorded."""

    def __init__(self, folder: str | Path, realtime: bool = False, *, restamp: bool = False,
                 clock: Clock = time.monotonic, sleep: Sleep = time.sleep) -> None:
        super().__init__(realtime, clock, sleep, restamp)
        self.folder = Path(folder)

    def open(self) -> None:
        """Read the frame index; raises RecordingError/FrameError for an unusable folder."""
        index = self.folder / FRAMES_INDEX
        try:
            lines = index.read_text(encoding="utf-8").splitlines()
        except OSError as err:
            raise RecordingError(f"cannot read {index}: {err}") from err
        entries = []
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                entries.append(_Entry(self.folder / row["file"], float(row["t_s"]),
                                      int(row["seq"]), Intrinsics.from_dict(row["intrinsics"])))
            except (ValueError, KeyError, TypeError, FrameError) as err:
                if number == len(lines):
                    break  # a last line cut short by a crash while recording
                raise RecordingError(f"{index}:{number}: {err}") from err
        self._entries = entries
        self._next = 0
        self._start = None


class PngFolderSource(_FileSource):
    """A folder of 16-bit depth PNGs with shared intrinsics, e.g. exported from a dataset.

    Times come from `timestamps.csv` (rows `file,t_s`; a header row is allowed) or, without
    it, from the file names (`<t_s>.png`). Frames play in time order; seq is the position.
    """

    def __init__(self, folder: str | Path, intrinsics: Intrinsics, realtime: bool = False, *,
                 restamp: bool = False, clock: Clock = time.monotonic,
                 sleep: Sleep = time.sleep) -> None:
        super().__init__(realtime, clock, sleep, restamp)
        self.folder = Path(folder)
        self.intrinsics = intrinsics

    def open(self) -> None:
        """List the frames; raises FrameError if a time cannot be found for one of them."""
        self.intrinsics.validate()
        if not self.folder.is_dir():
            raise FrameError(f"{self.folder} is not a folder")
        csv_path = self.folder / TIMESTAMPS_CSV
        timed = self._from_csv(csv_path) if csv_path.exists() else self._from_names()
        timed.sort(key=lambda item: (item[1], item[0].name))
        self._entries = [_Entry(path, t_s, seq, self.intrinsics)
                         for seq, (path, t_s) in enumerate(timed)]
        self._next = 0
        self._start = None

    def _from_csv(self, csv_path: Path) -> list[tuple[Path, float]]:
        timed = []
        with open(csv_path, newline="", encoding="utf-8") as handle:
            for number, row in enumerate(csv.reader(handle), start=1):
                if not row or not "".join(row).strip():
                    continue
                if len(row) < 2:
                    raise FrameError(f"{csv_path}:{number}: expected file,t_s")
                try:
                    t_s = float(row[1])
                except ValueError as err:
                    if number == 1:
                        continue  # a header row
                    raise FrameError(f"{csv_path}:{number}: bad t_s {row[1]!r}") from err
                timed.append((self.folder / row[0].strip(), t_s))
        return timed

    def _from_names(self) -> list[tuple[Path, float]]:
        timed = []
        for path in self.folder.glob("*.png"):
            try:
                timed.append((path, float(path.stem)))
            except ValueError as err:
                raise FrameError(f"{path.name}: no {TIMESTAMPS_CSV} and the name is not a "
                                 f"time in seconds") from err
        return timed
