"""The per-run figure is a sane PNG for static and moving worlds; the table lines up."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from avoidd.sim.optimum import optimum_path
from avoidd.sim.scenario_plot import format_table, write_run_png
from avoidd.sim.track import TrackSample
from avoidd.sim.world import load_world

WORLDS = Path(__file__).parents[2] / "worlds"
SPEED, DT = 2.0, 0.1


def _fly(points: np.ndarray) -> list[TrackSample]:
    """Landed, then the polyline at SPEED with yaw along it, then landed at its end."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = [TrackSample(0.0, *points[0], 0.0, 0.0, 0.0, 0.0, 4, True, True)]
    for k, s in enumerate(np.arange(0.0, cum[-1], SPEED * DT)):
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        if seg[i] == 0.0:
            continue
        u = (points[i + 1] - points[i]) / seg[i]
        p = points[i] + u * (s - cum[i])
        out.append(TrackSample((k + 1) * DT, *p, *(u * SPEED), math.atan2(u[1], u[0]), 4,
                               True, False))
    out.append(TrackSample(out[-1].t_s + DT, *points[-1], 0.0, 0.0, 0.0, 0.0, 4, True, True))
    return out


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("name", ["single_obstacle", "walking_people", "factory_line"])
def test_run_png_is_written(tmp_path: Path, name: str) -> None:
    world = load_world(WORLDS / f"{name}.yaml")
    wps = [(0.0, 0.0, 0.0), (0.0, 0.0, -2.0), (14.0, 0.0, -2.0), (14.0, 0.0, 0.0)]
    best = optimum_path(world, wps, 0.4)
    flown = np.array(best.points) + [0.0, 0.2, 0.0]
    track = _fly(flown)
    paths = [(1.0, best.points[1:-1], "planned"),
              (4.0, [p + np.array([0.0, 0.5, 0.0]) for p in flown[2:-1]], "replanned"),
              (6.0, flown[2:-1].tolist(), "replanned")]
    out = tmp_path / f"{name}.png"
    write_run_png(out, world=world, track=track, waypoints_ned=wps, paths=paths,
                  title=f"{name} seed 0 smooth", optimum_points=best.points)
    width, height = _png_size(out)
    assert 1000 <= width <= 2000 and 600 <= height <= 1200
    assert out.stat().st_size > 20_000


def test_run_png_without_optimum_or_paths(tmp_path: Path) -> None:
    world = load_world(WORLDS / "single_obstacle.yaml")
    track = _fly(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -2.0], [5.0, 0.0, -2.0]]))
    out = tmp_path / "bare.png"
    write_run_png(out, world=world, track=track, waypoints_ned=[], paths=[], title="bare")
    assert _png_size(out)[0] > 0


def test_format_table_aligns_columns() -> None:
    rows = [
        {"world": "single_obstacle", "seed": 0, "collision": False, "clear": 0.4123,
         "ratio": 1.0456},
        {"world": "dense_field", "seed": 12, "collision": True, "clear": -0.05, "ratio": None},
    ]
    columns = [("world", "world", ""), ("seed", "seed", "d"),
               ("collision", "hit", lambda v: "yes" if v else "no"),
               ("clear", "min clear m", ".2f"), ("ratio", "length/opt", ".3f"),
               ("missing", "extra", ".1f")]
    lines = format_table(rows, columns).splitlines()
    assert len(lines) == 4
    header, rule, first, second = lines
    assert rule.split() == ["-" * len(w) for w in rule.split()]
    starts = [i for i, c in enumerate(rule) if c == "-" and (i == 0 or rule[i - 1] == " ")]
    assert len(starts) == len(columns)
    assert header.startswith("world".ljust(len("single_obstacle")) + "  seed  hit")
    assert first.startswith("single_obstacle  ") and second.startswith("dense_field      ")
    # numbers right-aligned under their headers, text left-aligned
    ends = [s + len(w) for s, w in zip(starts, rule.split())]
    assert first[ends[1] - 1] == "0" and second[ends[1] - 2:ends[1]] == "12"
    assert first[ends[3] - 4:ends[3]] == "0.41" and second[ends[3] - 5:ends[3]] == "-0.05"
    assert first[starts[2]:starts[2] + 3] == "no " and second[starts[2]:starts[2] + 3] == "yes"
    assert second[ends[4] - 1] == "-"
    assert first.rstrip().endswith("-") and header.endswith("extra")
    assert format_table([], columns).splitlines()[0].split() == [
        "world", "seed", "hit", "min", "clear", "m", "length/opt", "extra"]
