"""Sensor-to-map cost on the noisy simulated D435 in `dense_field`, against the thesis.

The camera flies a lap round the field at 3 m/s while the vehicle spins at 45 deg/s, 640x480
at 30 Hz for 60 s (1800 frames). Each frame is rendered (not timed), then filtered and
inserted into the OctoMap exactly as the perception worker does (timed), on one core.
Frames are delivered on a 30 Hz clock to a latest-frame slot: a frame that arrives while the
previous one is still being processed waits, and is dropped if a newer one arrives first.
Spurious points are inserted obstacle voxels more than 0.3 m from any true surface.
Also measured on a sample of frames: open3d voxel + statistical outlier removal, the
per-frame PCL-style pipeline of the thesis, for its cost and its spurious share.

Run: .venv/bin/python bench/perception.py [--seconds 60]
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from baseline_open3d import open3d_baseline  # noqa: E402

from avoidd.config import default_config  # noqa: E402
from avoidd.geometry import Pose  # noqa: E402
from avoidd.perception.pipeline import PerceptionPipeline  # noqa: E402
from avoidd.perception.pose_ring import PoseSample  # noqa: E402
from avoidd.sensing.frame import DepthFrame, Intrinsics  # noqa: E402
from avoidd.settings_from_config import filter_settings, map_settings, mount  # noqa: E402
from avoidd.sim.depth_camera import CameraModel, render  # noqa: E402
from avoidd.sim.world import load_world  # noqa: E402

WORLD = Path(__file__).resolve().parents[1] / "worlds" / "dense_field.yaml"
FPS = 30.0
SPEED_M_S = 3.0
YAW_RATE_RAD_S = math.radians(45.0)
ALTITUDE_M = 2.0
THESIS_MAP_RATE_HZ = 2.0
LAP = [(0.5, -9.0), (19.5, -9.0), (19.5, 9.0), (0.5, 9.0)]  # round the field, NE metres


def lap_position(t_s: float) -> tuple[float, float, float]:
    """Where the camera is after t_s at 3 m/s along the closed lap."""
    legs = list(zip(LAP, LAP[1:] + LAP[:1]))
    lengths = [math.dist(a, b) for a, b in legs]
    s = (t_s * SPEED_M_S) % sum(lengths)
    for (a, b), length in zip(legs, lengths):
        if s <= length:
            f = s / length
            return (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, -ALTITUDE_M)
        s -= length
    return (LAP[0][0], LAP[0][1], -ALTITUDE_M)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--baseline-frames", type=int, default=30)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    cv2.setNumThreads(1)

    world = load_world(WORLD)
    model = CameraModel(seed=1, max_depth_m=10.0)  # the D435 sees past the 5 m obstacle range
    rng = model.rng()
    intr = Intrinsics(model.width, model.height, model.fx, model.fy, model.cx, model.cy,
                      model.depth_scale_m)
    config = default_config()
    pipeline = PerceptionPipeline(filter_settings(config), map_settings(config),
                                  mount(config.camera), config.perception.pose_tolerance_s)
    frames = int(args.seconds * FPS)
    busy_until = 0.0
    waiting: DepthFrame | None = None
    dropped = 0
    times_ms: list[float] = []
    spurious = inserted = 0
    max_leaves = 0
    baseline_ms: list[float] = []
    baseline_spurious = baseline_points = 0

    def handle(frame: DepthFrame, start_s: float) -> float:
        nonlocal spurious, inserted, max_leaves
        started = time.perf_counter()
        outcome = pipeline.process(frame)
        cost = time.perf_counter() - started
        times_ms.append(cost * 1000.0)
        if outcome.status == "inserted":
            # The obstacle voxels this frame put in, scored against the true world (untimed).
            d = world.distance_to_surface(pipeline.last_result.points_world, frame.t_s)
            spurious += int(np.count_nonzero(d > 0.3))
            inserted += len(d)
        max_leaves = max(max_leaves, pipeline.map.num_leaves)
        return start_s + cost

    for k in range(frames):
        t = k / FPS
        yaw = (YAW_RATE_RAD_S * t + math.pi) % (2 * math.pi) - math.pi
        pos = lap_position(t)
        body = Pose.from_euler(pos, 0.0, 0.0, yaw)
        for dt in (0.0, 0.5 / FPS):
            tp = t + dt
            pose_pos = lap_position(tp)
            pose_yaw = YAW_RATE_RAD_S * tp
            pipeline.add_pose(PoseSample(tp, pose_pos, 0.0, 0.0,
                                         (pose_yaw + math.pi) % (2 * math.pi) - math.pi))
        depth = render(model, world, t, body.compose(pipeline.mount), rng)
        frame = DepthFrame.checked(depth, intr, t, k)
        if k < args.baseline_frames:
            started = time.perf_counter()
            base = open3d_baseline(depth, intr, body.compose(pipeline.mount))
            baseline_ms.append((time.perf_counter() - started) * 1000.0)
            d = world.distance_to_surface(base, t)
            baseline_spurious += int(np.count_nonzero(d > 0.3))
            baseline_points += len(d)
        # The 30 Hz delivery clock: frame k arrives at t; the worker takes the newest.
        if waiting is not None and busy_until <= t:
            busy_until = handle(waiting, busy_until)
            waiting = None
        if busy_until <= t:
            busy_until = handle(frame, t)
        else:
            if waiting is not None:
                dropped += 1
            waiting = frame
    if waiting is not None:
        handle(waiting, busy_until)

    slowest = sorted(range(len(times_ms)), key=times_ms.__getitem__)[-3:]
    times = sorted(times_ms)
    median = statistics.median(times)
    p95 = times[int(0.95 * (len(times) - 1))]
    processed = len(times)
    map_rate_hz = processed / args.seconds
    leaves = pipeline.map.num_leaves
    memory_mb = pipeline.map.memory_bytes / 1e6
    ours_spurious = spurious / max(inserted, 1)
    base_spurious = baseline_spurious / max(baseline_points, 1)
    print(f"dense_field, {frames} frames 640x480 @ {FPS:g} Hz, {SPEED_M_S} m/s, 45 deg/s yaw")
    print(f"sensor-to-map (filters + OctoMap insert), one core: median {median:.1f} ms, "
          f"p95 {p95:.1f} ms (budget {1000 / FPS:.1f} ms)")
    print(f"frames dropped at {FPS:g} Hz: {dropped}; map updates {map_rate_hz:.1f} Hz = "
          f"{map_rate_hz / THESIS_MAP_RATE_HZ:.1f}x the thesis's {THESIS_MAP_RATE_HZ:g} Hz")
    print(f"spurious obstacle voxels (> 0.3 m from a true surface): {100 * ours_spurious:.3f} % "
          f"of {inserted}")
    print(f"open3d voxel + statistical outliers on {len(baseline_ms)} frames: median "
          f"{statistics.median(baseline_ms):.1f} ms, spurious {100 * base_spurious:.2f} %; "
          f"ours is {statistics.median(baseline_ms) / median:.1f}x faster")
    print(f"map: {leaves} leaves (max {max_leaves}), {memory_mb:.2f} MB")
    print("slowest frames: " + ", ".join(f"#{i} {times_ms[i]:.0f} ms" for i in slowest))
    print(json.dumps({
        "frames": frames,
        "median_ms": round(median, 2),
        "p95_ms": round(p95, 2),
        "dropped_frames": dropped,
        "spurious_fraction": round(ours_spurious, 5),
        "map_rate_hz": round(map_rate_hz, 2),
        "map_rate_vs_thesis": round(map_rate_hz / THESIS_MAP_RATE_HZ, 2),
        "open3d_median_ms": round(statistics.median(baseline_ms), 2),
        "open3d_spurious_fraction": round(base_spurious, 5),
        "speedup_vs_open3d": round(statistics.median(baseline_ms) / median, 2),
        "map_leaves": leaves,
        "map_max_leaves": max_leaves,
        "map_memory_mb": round(memory_mb, 3),
    }))


if __name__ == "__main__":
    main()
