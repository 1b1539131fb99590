"""What the local map costs: insert, recenter, snapshot, fcl rebuild and queries, on the
synthetic scenes of the map tests (a person walking past a hovering sensor; a flight down a
corridor of pillars at 5 m/s, with --long for 500 m).

Run: .venv/bin/python bench/map_costs.py [--long]
The last line is one JSON object.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import octomap

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "mapping")]
import shipped_settings  # noqa: E402
from fcl_map import FclBoxChecker, fcl_box_collides, fcl_octree  # noqa: E402
from map_scenes import FLOOR, Box, frame, walking_person, wall_x  # noqa: E402

from avoidd.mapping.local_map import LocalMap  # noqa: E402
from avoidd.mapping.snapshot import octree_from_snapshot  # noqa: E402

SIDE = [Box(np.array([-10.0, -3.23, -4.0]), np.array([620.0, -3.03, 0.0])),
        Box(np.array([-10.0, 3.03, -4.0]), np.array([620.0, 3.23, 0.0])),
        Box(np.array([-10.0, -10.0, 0.03]), np.array([620.0, 10.0, 0.2]))]
PILLARS = [Box.around((x + 0.03, 1.5 if (x // 10) % 2 else -1.5, -2.0), (0.4, 0.4, 4.0))
           for x in range(10, 620, 10)]


def ms(f, n: int = 1) -> float:
    start = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - start) / n * 1e3


FIGURES: dict[str, float] = {}


def stats(name: str, xs) -> tuple[float, float]:
    xs = np.asarray(xs)
    median, p95 = float(np.median(xs)), float(np.percentile(xs, 95))
    print(f"{name}: median {median:.2f} p95 {p95:.2f} max {xs.max():.2f} (n={len(xs)})")
    return median, p95


def snapshot_costs(m: LocalMap, label: str, key: str) -> None:
    print(f"-- {label}: {m.num_leaves} leaves, {m.memory_bytes / 1e6:.2f} MB")
    t = m.tree
    write = ms(t.write, 5)
    read = ms(lambda: octomap.OcTree.read(t.write()), 5) - write
    total = ms(lambda: m.snapshot(0.0), 5)
    print(f"   write {write:.2f}  read {read:.2f}  snapshot total {total:.2f} ms")
    s = m.snapshot(0.0)
    FIGURES[f"{key}_leaves"] = m.num_leaves
    FIGURES[f"{key}_snapshot_ms"] = round(total, 2)
    FIGURES[f"{key}_fcl_rebuild_ms"] = round(ms(lambda: fcl_octree(s), 5), 2)
    print(f"   snapshot leaves {s.num_leaves}, {len(s.binary) / 1e3:.0f} kB; "
          f"readBinary {ms(lambda: octree_from_snapshot(s), 5):.2f} ms; "
          f"fcl rebuild {ms(lambda: fcl_octree(s), 5):.2f} ms")
    copy = octomap.OcTree.read(t.write())
    print(f"   (live writeBinary, for reference, would cost {ms(copy.writeBinary):.2f} ms "
          "the first time)")


def hover_person() -> LocalMap:
    m = LocalMap(shipped_settings.local_map(), center_world=np.array([0.0, 0.0, -1.0]))
    o = np.array([0.0, 0.0, -1.0])
    ins, pts = [], []
    for i in range(300):
        t = i / 30
        person = walking_person(t % 6.0, -3.0, 1.2, 2.5)
        s = m.insert(frame(o, [wall_x(4.03), FLOOR, person]), o, t)
        ins.append(s.ms)
        pts.append(s.points)
    print(f"hovering, person walking, {np.median(pts):.0f} points per frame")
    median, p95 = stats("  insert ms", ins)
    FIGURES.update(hover_insert_median_ms=round(median, 2), hover_insert_p95_ms=round(p95, 2))
    return m


def flight(step_m: float, dist_m: float) -> LocalMap:
    m = LocalMap(shipped_settings.local_map(), center_world=np.array([0.0, 0.0, -1.5]))
    ins, rec, leaves = [], [], []
    for i, x in enumerate(np.arange(0.0, dist_m, step_m)):
        pos = np.array([x, 0.0, -1.5])
        boxes = SIDE + [p for p in PILLARS if abs(p.lo[0] - x) < 12]
        ins.append(m.insert(frame(pos, boxes), pos, i / 30).ms)
        start = time.perf_counter()
        m.recenter(pos)
        rec.append((time.perf_counter() - start) * 1e3)
        leaves.append(ins and m.num_leaves)
    print(f"flight {dist_m:.0f} m at {step_m * 30:.1f} m/s (30 Hz)")
    median, p95 = stats("  insert ms", ins)
    key = f"flight_{dist_m:.0f}m"
    FIGURES.update({f"{key}_insert_median_ms": round(median, 2),
                    f"{key}_insert_p95_ms": round(p95, 2),
                    f"{key}_max_leaves": max(leaves),
                    f"{key}_memory_mb": round(m.memory_bytes / 1e6, 3)})
    stats("  recenter ms (all calls)", rec)
    moved = [r for r in rec if r > 0.3]
    if moved:
        stats("  recenter ms (passes that delete)", moved)
    print(f"  leaves: max {max(leaves)}, end {leaves[-1]}; memory end "
          f"{m.memory_bytes / 1e6:.2f} MB (octomap's memoryUsage() claims "
          f"{m.tree.memoryUsage() / 1e6:.2f} MB)")
    return m


def queries(m: LocalMap) -> None:
    drone = np.array([0.25, 0.25, 0.1])
    o = np.array([0.0, 0.0, -1.0])
    for name, c in [("free", o + [1.5, 0, 0]), ("occupied", o + [4.1, 0, 0]),
                    ("unknown", o + [4.7, 0, 0])]:
        box_us = ms(lambda c=c: m.state_of_box(c, drone), 2000) * 1e3
        print(f"  state_of_box {name}: {box_us:.1f}"
              f" us, state_at {ms(lambda c=c: m.state_at(c), 2000) * 1e3:.1f} us")
        FIGURES[f"state_of_box_{name}_us"] = round(box_us, 1)
    tree = fcl_octree(m.snapshot(0.0))
    checker = FclBoxChecker(tree, drone)
    for name, c in [("free", o + [1.5, 0, 0]), ("occupied", o + [4.1, 0, 0])]:
        reuse = ms(lambda c=c: checker.collides(c), 2000) * 1e3
        fresh = ms(lambda c=c: fcl_box_collides(tree, c, drone), 2000) * 1e3
        print(f"  fcl {name}: checker {reuse:.1f} us, fcl_box_collides {fresh:.1f} us")
        FIGURES[f"fcl_box_{name}_us"] = round(reuse, 1)
    print(f"  occupied_centres(): {ms(m.occupied_centres, 3):.1f} ms")


if __name__ == "__main__":
    hovered = hover_person()
    queries(hovered)
    snapshot_costs(hovered, "hover map", "hover")
    snapshot_costs(flight(1 / 6, 8.0), "after 8 m at 5 m/s", "flight_8m")
    snapshot_costs(flight(1 / 6, 60.0), "after 60 m at 5 m/s", "flight_60m")
    if "--long" in sys.argv:
        snapshot_costs(flight(1 / 6, 500.0), "after 500 m at 5 m/s", "flight_500m")
    print(json.dumps(FIGURES))
