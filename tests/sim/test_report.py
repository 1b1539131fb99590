"""Flight summary numbers on synthetic tracks, and the flight PNG."""

from __future__ import annotations

import struct
import subprocess
import sys
from collections.abc import Sequence

import numpy as np
import pytest

from avoidd.sim.report import FlightSummary, MapView, format_summary, summarize, write_flight_png
from avoidd.sim.track import TrackSample

SPEED = 2.0
DT = 0.1
HOME = (0.0, 0.0, 0.0)
SQUARE_WPS = [HOME, (0.0, 0.0, -10.0), (20.0, 0.0, -10.0), (20.0, 20.0, -10.0),
              (0.0, 20.0, -10.0), (0.0, 0.0, -10.0), HOME]


def fly(vertices: Sequence[tuple[float, float, float]], ground_s: float = 2.0,
        t0: float = 0.0) -> list[TrackSample]:
    """Landed at the first vertex, the polyline flown at SPEED (every vertex sampled), landed."""
    v = np.asarray(vertices, dtype=float)
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    s = np.unique(np.concatenate((np.arange(0.0, cum[-1], SPEED * DT), cum)))

    def sample(t: float, p, vel, landed: bool) -> TrackSample:
        return TrackSample(t, *map(float, p), *map(float, vel), 0.0, 3, True, landed)

    out = []
    n_ground = round(ground_s / DT)
    for k in range(n_ground):
        out.append(sample(t0 + k * DT, v[0], (0, 0, 0), True))
    t_air = t0 + n_ground * DT
    for k, sk in enumerate(s):
        i = min(int(np.searchsorted(cum, sk, side="right")) - 1, len(seg) - 1)
        p = v[i] + (v[i + 1] - v[i]) * ((sk - cum[i]) / seg[i])
        vel = (v[i + 1] - v[i]) / seg[i] * SPEED
        out.append(sample(t_air + k * DT, p, vel, False))
    t_end = out[-1].t_s
    for k in range(1, n_ground + 1):
        out.append(sample(t_end + k * DT, v[-1], (0, 0, 0), True))
    return out


def test_square_flown_exactly() -> None:
    track = fly(SQUARE_WPS)
    s = summarize(track, SQUARE_WPS)

    assert s.distance_m == pytest.approx(100.0)
    assert s.duration_s == pytest.approx(100.0 / SPEED + DT)  # take-off to touchdown sample
    assert s.max_deviation_m == pytest.approx(0.0, abs=1e-9)
    assert len(s.waypoint_miss_m) == 7
    assert s.waypoint_miss_m == pytest.approx([0.0] * 7, abs=1e-9)
    assert s.max_speed_m_s == pytest.approx(SPEED)
    assert s.landed_at == pytest.approx(HOME)


def test_square_flown_two_metres_high() -> None:
    track = fly([(n, e, d - 2.0 if d else 0.0) for n, e, d in SQUARE_WPS])
    s = summarize(track, SQUARE_WPS)

    assert s.max_deviation_m == pytest.approx(2.0)
    # Waypoints 1 and 5 sit on the climb and descent, which pass through them.
    assert s.waypoint_miss_m == pytest.approx([0.0, 0.0, 2.0, 2.0, 2.0, 0.0, 0.0], abs=1e-9)
    assert s.distance_m == pytest.approx(104.0)


def test_lateral_offset_is_measured_on_the_segment_not_just_at_waypoints() -> None:
    wps = [(0.0, 0.0, -10.0), (100.0, 0.0, -10.0)]
    track = fly([(0.0, 2.5, -10.0), (50.0, 4.0, -10.0), (100.0, 2.5, -10.0)], ground_s=0.0)
    s = summarize(track, wps)

    assert s.max_deviation_m == pytest.approx(4.0, abs=1e-6)  # midway, 50 m from any waypoint
    assert s.waypoint_miss_m == pytest.approx([2.5, 2.5])
    assert s.landed_at is None  # never landed: duration runs to the last sample
    assert s.duration_s == pytest.approx(track[-1].t_s - track[0].t_s)


def test_climb_counts_as_deviation_when_waypoints_start_in_the_air() -> None:
    s = summarize(fly(SQUARE_WPS), SQUARE_WPS[1:-1])
    assert s.max_deviation_m == pytest.approx(10.0)  # on the ground under waypoint 0


def test_misses_follow_mission_order() -> None:
    # Home is both first and last waypoint; touchdown lands nearer home than the start. A
    # greedy "nearest sample" would give home the touchdown and leave nothing for waypoint 1.
    wps = [HOME, (30.0, 0.0, -10.0), HOME]
    s = summarize(fly([(0.3, 0.0, 0.0), (30.0, 0.0, -10.0), HOME]), wps)
    assert s.waypoint_miss_m == pytest.approx([0.3, 0.0, 0.0], abs=1e-9)


def test_repeated_waypoint_is_matched_on_each_pass() -> None:
    a, b = (0.0, 0.0, -10.0), (40.0, 0.0, -10.0)
    wps = [a, b, a, (0.0, 30.0, -10.0)]
    track = fly([a, b, a, (0.0, 30.0, -10.0)], ground_s=0.0)
    assert summarize(track, wps).waypoint_miss_m == pytest.approx([0.0] * 4, abs=1e-9)


def test_multiple_flights_run_from_first_takeoff_to_last_touchdown() -> None:
    first = fly([HOME, (0.0, 0.0, -5.0), HOME])
    second = fly([HOME, (0.0, 0.0, -5.0), (10.0, 0.0, -5.0)], t0=first[-1].t_s + DT)
    track = first + second
    s = summarize(track, [HOME])
    takeoff = next(x for x in track if not x.landed)
    touchdown = track[max(i for i, x in enumerate(track) if not x.landed) + 1]
    assert s.duration_s == pytest.approx(touchdown.t_s - takeoff.t_s)
    assert s.landed_at == pytest.approx((10.0, 0.0, -5.0))
    assert s.distance_m == pytest.approx(25.0)


def test_ground_only_and_empty_tracks() -> None:
    ground = [TrackSample(k * DT, 1.0, 2.0, 0.0, 0, 0, 0, 0.0, 0, False, True) for k in range(5)]
    s = summarize(ground, [HOME])
    assert (s.duration_s, s.max_deviation_m, s.distance_m, s.landed_at) == (0.0, 0.0, 0.0, None)
    assert s.waypoint_miss_m == pytest.approx([np.hypot(1.0, 2.0)])

    empty = summarize([], [HOME, HOME])
    assert (empty.distance_m, empty.max_speed_m_s, empty.duration_s) == (0.0, 0.0, 0.0)
    assert empty.waypoint_miss_m == [float("inf")] * 2
    assert summarize(fly(SQUARE_WPS), []).waypoint_miss_m == []


def test_format_summary_lines() -> None:
    s = FlightSummary(distance_m=412.345, duration_s=83.21, max_deviation_m=1.234,
                      waypoint_miss_m=[0.0, 0.456], max_speed_m_s=5.04,
                      landed_at=(0.1, -0.2, 0.0))
    assert format_summary(s).splitlines() == [
        "flight time 83.2 s, distance 412.3 m, max speed 5.0 m/s",
        "max deviation from the planned segments 1.23 m",
        "waypoint misses (m): #0 0.00, #1 0.46",
        "landed at N 0.10 E -0.20 D 0.00 m",
    ]
    assert format_summary(
        FlightSummary(0.0, 0.0, 0.0, [], 0.0, None)).splitlines()[-2:] == [
        "waypoint misses (m): none", "did not land"]


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_png_is_written(tmp_path) -> None:
    path = tmp_path / "flight.png"
    write_flight_png(path, fly(SQUARE_WPS), SQUARE_WPS, title="square")
    data = path.read_bytes()
    assert _png_size(data) == (1300, 750)
    assert 20_000 < len(data) < 1_000_000
    assert data.endswith(b"IEND\xaeB`\x82")


def test_png_with_the_map_panel(tmp_path) -> None:
    path = tmp_path / "map.png"
    wall = np.array([[5.05, e, -1.05] for e in np.arange(-1.0, 1.0, 0.1)])
    outline = np.array([[5.0, -1.0], [5.2, -1.0], [5.2, 1.0], [5.0, 1.0]])
    view = MapView(wall, 0.1, [outline], slice_down_m=(-100.0, -0.3))
    write_flight_png(path, fly(SQUARE_WPS), SQUARE_WPS, title="square", map_view=view)
    assert _png_size(path.read_bytes()) == (1950, 750)  # a third column for the map


def test_png_of_an_empty_track(tmp_path) -> None:
    path = tmp_path / "empty.png"
    write_flight_png(path, [], [])
    assert _png_size(path.read_bytes()) == (1300, 750)


def test_importing_report_does_not_load_matplotlib() -> None:
    code = "import sys, avoidd.sim.report; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
