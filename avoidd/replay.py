"""Rebuild the map of a recorded flight, deterministically and as fast as the CPU allows.

The tlog's MAVLink chunks go through the real `Companion`, so poses are extracted and
TIMESYNC-mapped by the same code as in flight; the frames go through the real
`PerceptionPipeline` with the worker's rule that a frame waits for the poses to catch up
with it. Both streams are merged by their recorded times: no clock and no process, so the
same folder gives the same map, byte for byte, every time.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avoidd.companion import Companion
from avoidd.config import Config, ConfigError, default_config, load_config
from avoidd.mapping.snapshot import MapSnapshot
from avoidd.mavlink.timesync import TimeSync
from avoidd.perception.pipeline import PendingFrames, PerceptionPipeline, PerceptionStats
from avoidd.perception.pose_ring import PoseSample
from avoidd.progress import Progress
from avoidd.sensing.frame import FrameError
from avoidd.sensing.recording import RecordingError, read_tlog
from avoidd.sensing.replay_source import ReplaySource
from avoidd.sensing.source import SourceStats
from avoidd.settings_from_config import filter_settings, map_settings, mount

__all__ = ["ReplayResult", "main", "plot_map", "replay_recording"]


@dataclass(frozen=True)
class ReplayResult:
    pipeline: PerceptionPipeline  # the final one: its map, pose history and stats
    stats: PerceptionStats
    snapshot: MapSnapshot  # stamped with the last recorded time
    frames: int  # frames read from the recording (unreadable ones are in `source`)
    messages: int  # MAVLink messages fed to the Companion
    source: SourceStats
    track_ned: np.ndarray  # (N, 3) every pose the Companion extracted, in order


class _PoseList(list[PoseSample]):
    """The Companion's pose sink in replay: poses in order, nothing shared."""

    autopilot_offset_s: float | None = None

    def write(self, sample: PoseSample) -> None:
        self.append(sample)


class _RecordedTimeSync(TimeSync):
    """Takes every recorded TIMESYNC reply as ours: the live daemon sent the requests they
    answer, which the recording does not hold (only what the daemon received)."""

    def on_reply(self, tc1: int, ts1: int, now: float) -> bool:
        self._pending.add(ts1)
        return super().on_reply(tc1, ts1, now)


def _chunks(messages: Iterable[tuple[float, bytes]]) -> Iterator[tuple[float, bytes]]:
    """Messages with one timestamp came in one received chunk: feed them as one again."""
    t_chunk, parts = None, []
    for t_s, data in messages:
        if parts and t_s != t_chunk:
            yield t_chunk, b"".join(parts)
            parts = []
        t_chunk = t_s
        parts.append(data)
    if parts:
        yield t_chunk, b"".join(parts)


# After each frame: the pipeline, the frame's time, the newest pose's position (None yet).
FrameHook = Callable[[PerceptionPipeline, float, "tuple[float, float, float] | None"], None]


def replay_recording(folder: Path, config: Config,
                     after_frame: FrameHook | None = None,
                     on_frame: Callable[[int, int], None] | None = None) -> ReplayResult:
    """Replay `folder` with `config`'s mount, filters and map; RecordingError or FrameError
    when the folder is not a usable recording (a half-written last line or message, as a
    crash leaves, is skipped). `after_frame` sees the map as it was after each frame (the
    report samples it); `on_frame(done, total)` after each frame: progress."""
    folder = Path(folder)
    source = ReplaySource(folder)
    source.open()
    chunks = list(_chunks(read_tlog(folder)))
    pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                  mount(config.camera), config.perception.pose_tolerance_s,
                                  keep_timings=True)
    pending = PendingFrames(pipeline, config.perception.pose_wait_s)
    poses = _PoseList()
    companion: Companion | None = None
    next_chunk = 0
    messages = 0
    now = chunks[0][0] if chunks else 0.0

    def feed_until(t_s: float) -> None:
        nonlocal companion, next_chunk, messages, now
        while next_chunk < len(chunks) and chunks[next_chunk][0] <= t_s:
            now, data = chunks[next_chunk]
            next_chunk += 1
            if companion is None:
                companion = Companion(config, now, poses)
                companion.session.timesync = _RecordedTimeSync()
            before_msgs, before_poses = companion.session.messages_in, len(poses)
            companion.receive(data, now)
            messages += companion.session.messages_in - before_msgs
            for sample in poses[before_poses:]:
                pipeline.add_pose(sample)
            pending.offer(None, now)

    frames = 0
    while (frame := source.read(0.0)) is not None:
        frames += 1
        feed_until(frame.t_s)
        now = max(now, frame.t_s)
        pending.offer(frame, now)
        if after_frame is not None:
            after_frame(pipeline, frame.t_s, poses[-1].position_ned if poses else None)
        if on_frame is not None:
            on_frame(frames, len(source))
    feed_until(math.inf)
    pending.offer(None, math.inf)  # the recording is over: place the last frame as it is
    track = np.array([p.position_ned for p in poses], float).reshape(-1, 3)
    return ReplayResult(pipeline, pipeline.stats, pipeline.map.snapshot(now), frames,
                        messages, source.stats, track)


def summary(result: ReplayResult) -> str:
    st, src = result.stats, result.source
    ms = np.asarray(st.total_ms)
    timing = (f"median {np.median(ms):.1f} ms, p95 {np.percentile(ms, 95):.1f} ms"
              if len(ms) else "no frame processed")
    return "\n".join([
        f"frames: {result.frames} read, {src.dropped} unreadable; "
        f"{result.messages} MAVLink messages, {len(result.track_ned)} poses",
        f"mapped {st.inserted}, no pose {st.dropped_no_pose}, empty {st.empty}",
        f"per frame: {timing}",
        f"map: {result.snapshot.num_leaves} leaves, "
        f"{len(result.pipeline.map.occupied_centres())} occupied voxels",
    ])


def plot_map(result: ReplayResult, path: Path) -> None:
    """Occupied voxels seen from above (north up), coloured by height, with the track."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    occupied = result.pipeline.map.occupied_centres()
    occupied = occupied[np.argsort(-occupied[:, 2], kind="stable")]  # seen from above: top last
    fig, ax = plt.subplots(figsize=(7, 7))
    if len(occupied):
        dots = ax.scatter(occupied[:, 1], occupied[:, 0], c=-occupied[:, 2], s=2,
                          cmap="viridis", marker="s")
        fig.colorbar(dots, ax=ax, label="height above origin (m)")
    track = result.track_ned
    if len(track):
        ax.plot(track[:, 1], track[:, 0], color="tab:red", lw=1, label="vehicle")
        ax.legend(loc="upper right")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{len(occupied)} occupied voxels, {result.stats.inserted} frames mapped")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    """`avoidd replay DIR [--config FILE] [--png OUT.png]`: 0, or 2 with the problem."""
    try:
        config = default_config() if args.config is None else load_config(args.config)
        bar = Progress("frames")
        try:
            result = replay_recording(args.folder, config, on_frame=bar.update)
        finally:
            bar.close()
    except (ConfigError, RecordingError, FrameError) as err:
        print(f"avoidd replay: {err}", file=sys.stderr)
        return 2
    print(f"replayed {args.folder}")
    print(summary(result))
    if args.png is not None:
        try:
            plot_map(result, args.png)
        except OSError as err:
            print(f"avoidd replay: cannot write {args.png}: {err}", file=sys.stderr)
            return 2
        print(f"wrote {args.png}")
    return 0
