"""`avoidd report FLIGHT_DIR`: read a recording folder, replay its frames for the map, and
write report.html beside them. The I/O around the pure parts (flight, figures, page).

The map comes from a replay of the recorded frames through the same perception code as in
flight (avoidd.replay), sampled every `MAP_SAMPLE_S` of recorded time: the rolling map of
that moment gives the distance to the nearest occupied voxel, and every voxel occupied at
some sample goes on the top-down map.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from avoidd.config import Config, ConfigError, default_config, load_config
from avoidd.mavlink.codec import Codec
from avoidd.report.events import read_events
from avoidd.report.figures import figures
from avoidd.report.flight import FlightRecord, MapTrace, read_flight
from avoidd.report.page import render_page
from avoidd.sensing.frame import FrameError
from avoidd.sensing.recording import (
    FRAMES_INDEX,
    TLOG,
    TLOG_INFO,
    RecordingError,
    read_tlog,
    source_of,
)

__all__ = ["MAP_SAMPLE_S", "REPORT", "MapSampler", "main", "nearest_clearance",
           "read_recording", "write_report"]

REPORT = "report.html"
MAP_SAMPLE_S = 0.5
GROUND_BAND_M = 0.3  # voxels within this of the take-off height are the ground, not obstacles

# A simulated flight's clearance to its true world: (T, 2) t_s and metres, from the record.
TrueClearance = Callable[[FlightRecord], np.ndarray]


def nearest_clearance(occupied_ned: np.ndarray, position_ned, ground_band_m: float) -> float:
    """Distance from `position_ned` to the nearest occupied voxel centre that is not the
    ground at take-off height (down >= -ground_band_m); NaN when there is none."""
    occupied = np.asarray(occupied_ned, float).reshape(-1, 3)
    occupied = occupied[occupied[:, 2] < -ground_band_m]
    if not len(occupied):
        return float("nan")
    return float(np.linalg.norm(occupied - np.asarray(position_ned, float), axis=1).min())


class MapSampler:
    """The replay's after-frame hook: every `every_s` of recorded time, the clearance
    from the newest pose, and the occupied voxels kept by key for the top-down map."""

    def __init__(self, resolution_m: float, every_s: float = MAP_SAMPLE_S,
                 ground_band_m: float = GROUND_BAND_M) -> None:
        self.resolution_m = resolution_m
        self.every_s = every_s
        self.ground_band_m = ground_band_m
        self._next_s = -np.inf
        self._keys: set[tuple[int, int, int]] = set()
        self.samples: list[tuple[float, float, float, float, float]] = []

    def __call__(self, pipeline, t_s: float, position_ned) -> None:
        if position_ned is None or t_s < self._next_s:
            return
        self._next_s = t_s + self.every_s
        occupied = pipeline.map.occupied_centres()
        self.samples.append((t_s, nearest_clearance(occupied, position_ned,
                                                    self.ground_band_m), *position_ned))
        keys = np.floor(occupied / self.resolution_m).astype(np.int64)
        self._keys.update(map(tuple, keys.tolist()))

    def trace(self) -> MapTrace:
        keys = np.array(sorted(self._keys), float).reshape(-1, 3)
        centres = (keys + 0.5) * self.resolution_m
        centres = centres[centres[:, 2] < -self.ground_band_m]
        return MapTrace(self.resolution_m, centres, np.array(self.samples, float).reshape(-1, 5))


def _tlog_info(folder: Path) -> dict:
    path = folder / TLOG_INFO
    try:
        return json.loads(path.read_text("utf-8")) if path.exists() else {}
    except (OSError, ValueError) as err:
        raise RecordingError(f"cannot read {path}: {err}") from err


def read_recording(folder: str | Path, config: Config) -> FlightRecord:
    """The flight in a recording folder, its map replayed when it holds frames; raises
    RecordingError or FrameError when the folder is not a usable recording."""
    folder = Path(folder)
    if not (folder / TLOG).exists():
        raise RecordingError(f"{folder} holds no {TLOG} (not a recording folder)")
    info = _tlog_info(folder)
    own = info.get("own_component_id")
    codec = Codec(0, 0)

    def messages():
        for t_s, frame in read_tlog(folder, sent=True):
            ours = own is not None and source_of(frame)[1] == own
            for msg in codec.decode(frame):
                yield t_s, msg, ours

    rec = read_flight(messages(), read_events(folder), float(info.get("clock_to_wall_s", 0)))
    if (folder / FRAMES_INDEX).exists():
        from avoidd.replay import replay_recording  # the perception pipeline, only if needed

        sampler = MapSampler(config.map.resolution_m)
        replay_recording(folder, config, sampler)
        rec.map = sampler.trace()
    return rec


def write_report(folder: str | Path, config: Config, out: str | Path | None = None,
                 true_clearance: TrueClearance | None = None) -> Path:
    """Read, compute, render and write the page (atomically: a browser never opens half
    of one); returns its path."""
    folder = Path(folder)
    rec = read_recording(folder, config)
    truth = true_clearance(rec) if true_clearance is not None else None
    fig = figures(rec, truth)
    notes = []
    if len(rec.true_track) and truth is None:
        notes.append("Recorded from the simulator (SIM_STATE): pass --world to add the "
                     "clearance to the true world.")
    if not rec.events:
        notes.append("The recording has no events.jsonl: replans, brakes and holds are "
                     "not known.")
    page = render_page(rec, fig, f"avoidd flight report: {folder.resolve().name}", truth, notes)
    path = Path(out) if out is not None else folder / REPORT
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path


def main(args: argparse.Namespace, true_clearance: TrueClearance | None = None) -> int:
    """`avoidd report DIR [--config FILE] [--out FILE] [--world FILE]`: 0, or 2 with the
    problem in one line."""
    if args.background:
        os.nice(10)  # after a landing: the daemon (and a next take-off) come first
    try:
        config = default_config() if args.config is None else load_config(args.config)
        path = write_report(args.folder, config, args.out, true_clearance)
    except (ConfigError, RecordingError, FrameError) as err:
        print(f"avoidd report: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"avoidd report: cannot write the report: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0
