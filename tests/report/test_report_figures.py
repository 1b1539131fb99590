"""The flight report's pure parts, by table: a recording's messages read into a record, the
holds, replans and mission passes computed from it, the clearance to the map, the charts'
ticks, the page's sections, and the daemon's landing trigger."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from avoidd.geo import GeoPoint, ned_to_geo
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.report.events import EVENTS, EventsFile, read_events
from avoidd.report.figures import Hold, Replan, figures, holds_of, item_passes, replans_of
from avoidd.report.flight import MapTrace, read_flight
from avoidd.report.landings import Landings
from avoidd.report.main import MapSampler, nearest_clearance
from avoidd.report.page import render_page
from avoidd.report.svg import nice_ticks, top_columns

AP = Codec(1, 1)
GCS = Codec(255, 190)
OURS = Codec(1, 197)
READER = Codec(0, 0)
ORIGIN = GeoPoint(45.0, 7.0, 200.0)
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def _hb(codec: Codec, armed: bool, mode: int = 4, kind: int = mavlink.MAV_TYPE_QUADROTOR):
    autopilot = (mavlink.MAV_AUTOPILOT_INVALID if kind == mavlink.MAV_TYPE_GCS
                 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    return codec.mav.heartbeat_encode(kind, autopilot, ARMED if armed else 0, mode, 4)


def _pos(ms: int, n: float, e: float, d: float, vn: float = 0.0):
    return AP.mav.local_position_ned_encode(ms, n, e, d, vn, 0.0, 0.0)


def _item(seq: int, cmd: int, n: float = 0.0, e: float = 0.0, alt: float = 0.0):
    g = ned_to_geo(ORIGIN, n, e, 0.0)
    return AP.mav.mission_item_int_encode(
        0, 0, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, 0, 0, 0, 0,
        round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), alt, mavlink.MAV_MISSION_TYPE_MISSION)


def _geo(msg_kind: str):
    lat, lon, alt = round(ORIGIN.lat_deg * 1e7), round(ORIGIN.lon_deg * 1e7), 200_000
    if msg_kind == "origin":
        return AP.mav.gps_global_origin_encode(lat, lon, alt)
    return AP.mav.home_position_encode(lat, lon, alt, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)


def _flight_messages():
    """Ground, arm, take off to 2 m, fly 10 m north at 2 m/s, land, disarm; a ground
    station's HEARTBEAT (disarmed, another mode), STATUSTEXT and upload interleaved. Each
    message as read from a tlog: packed by its sender, decoded."""
    wp, mission = mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_MISSION_TYPE_MISSION
    ap = [(0.0, _hb(AP, False, 0)), (0.1, _geo("origin")), (0.1, _geo("home")),
          (0.2, AP.mav.mission_count_encode(0, 0, 4, mission)), (0.3, _item(0, wp)),
          (0.3, _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, alt=2.0)),
          (0.3, _item(2, wp, 10.0, 0.0, 2.0)), (0.3, _item(3, mavlink.MAV_CMD_NAV_LAND)),
          (1.0, _hb(AP, True))]
    for k in range(21):  # 1..11 s at 2 Hz: 2 m up, north 0 -> 10 m (each 0.5 s 0.5 m)
        t = 1.0 + 0.5 * k
        ap.append((t, _pos(1000 + 500 * k, 0.5 * k, 0.0, -2.0, 1.0)))
        ap.append((t, _pos(1000 + 500 * k, 0.5 * k, 0.0, -2.0, 1.0)))  # repeated
    ap.append((12.0, _hb(AP, False, 9)))
    gcs = [(1.0, _hb(GCS, False, 6, mavlink.MAV_TYPE_GCS)),
           (6.0, GCS.mav.statustext_encode(4, b"hello from the GCS")),
           # an upload overheard, and a stray position: not the autopilot's
           (1.5, GCS.mav.mission_count_encode(1, 1, 2, mission)),
           (1.5, GCS.mav.local_position_ned_encode(9, 99.0, 0, 0, 0, 0, 0))]
    ours = [(5.0, OURS.mav.statustext_encode(6, b"avoidd: item 1: take-off"))]
    out = [(t, _wire(AP, m), False) for t, m in ap] + \
        [(t, _wire(GCS, m), False) for t, m in gcs] + [(t, _wire(OURS, m), True) for t, m in ours]
    return sorted(out, key=lambda e: e[0])


def _wire(sender: Codec, msg):
    return READER.decode(msg.pack(sender.mav))[0]


def test_a_recording_reads_into_the_autopilots_track_states_mission_and_texts():
    rec = read_flight(_flight_messages(), [], clock_to_wall_s=1e9)
    assert rec.track.shape == (21, 7)  # the repeated LOCAL_POSITION_NED counted once
    assert rec.armed == [(0.0, False), (1.0, True), (12.0, False)]  # not the GCS's
    assert [m for _, m in rec.modes] == ["STABILIZE", "GUIDED", "LAND"]
    assert [i.seq for i in rec.mission] == [0, 1, 2, 3]
    assert rec.flights == [(1.0, 12.0)]
    assert [(t.text, t.ours) for t in rec.texts] == [("avoidd: item 1: take-off", True),
                                                     ("hello from the GCS", False)]
    assert rec.first_s == 0.0 and rec.last_s == 12.0


def test_figures_of_a_straight_flight():
    rec = read_flight(_flight_messages(), [])
    fig = figures(rec)
    assert fig.flight_time_s == pytest.approx(11.0)
    assert fig.distance_m == pytest.approx(10.0)
    assert fig.max_speed_m_s == pytest.approx(1.0)
    assert fig.max_altitude_m == pytest.approx(2.0)
    passes = {p.seq: p for p in fig.items}
    assert passes[1].kind == "takeoff" and passes[1].closest_m == pytest.approx(0.0, abs=1e-3)
    assert passes[2].closest_m == pytest.approx(0.0, abs=1e-2) and passes[2].at_s == 11.0
    # the landing point is home, the track ended 2 m above it (no descent recorded)
    assert passes[3].kind == "land" and passes[3].closest_m == pytest.approx(2.0)
    assert fig.map_closest is None and fig.true_closest is None


@pytest.mark.parametrize(("drop", "problem"), [
    ("mission", "no mission download"), ("origin", "no GPS_GLOBAL_ORIGIN"),
])
def test_mission_items_not_placed_say_why(drop, problem):
    rec = read_flight(_flight_messages(), [])
    if drop == "mission":
        rec.mission = []
    else:
        rec.origin = None
    items, why = item_passes(rec)
    assert items == [] and problem in why


def _h(t, action, *reasons):
    return {"t_s": t, "kind": "health", "action": action, "reasons": list(reasons)}


@pytest.mark.parametrize(("events", "holds"), [
    ([], []),
    ([_h(1, "hold", "camera lost 0.31 s"), _h(3, "ok")],
     [Hold(1, 3, "hold", ("camera lost 0.31 s",))]),
    # a second reason joins, the first is not repeated with its new age; the worst rung wins
    ([_h(1, "hold", "map stale 5.1 s"), _h(2, "hold", "map stale 6.0 s", "pose stale 0.60 s"),
      _h(2.5, "stop", "no autopilot heartbeat 3.0 s"), _h(4, "ok")],
     [Hold(1, 4, "stop", ("map stale 5.1 s", "pose stale 0.60 s",
                          "no autopilot heartbeat 3.0 s"))]),
    ([_h(1, "hold", "planner down"), _h(2, "ok"), _h(5, "hold", "camera frozen 1.00 s")],
     [Hold(1, 2, "hold", ("planner down",)), Hold(5, None, "hold", ("camera frozen 1.00 s",))]),
    ([_h(1, "ok")], []),
])
def test_holds_from_health_events(events, holds):
    assert holds_of(events) == holds


def _p(t, replan, reason="blocked"):
    return {"t_s": t, "kind": "path", "replan": replan, "reason": reason, "points": []}


@pytest.mark.parametrize(("events", "replans"), [
    ([_p(1, False)], []),
    ([_p(1, False), _p(2, True), {"t_s": 2.1, "kind": "replan_flown", "latency_s": 0.15}],
     [Replan(2, "blocked", 0.15)]),
    # replaced before flown: the flown latency belongs to the newer one
    ([_p(2, True), _p(2.05, True, "strayed"),
      {"t_s": 2.2, "kind": "replan_flown", "latency_s": 0.2}],
     [Replan(2, "blocked", None), Replan(2.05, "strayed", 0.2)]),
    ([{"t_s": 0.5, "kind": "replan_flown", "latency_s": 0.1}], []),
])
def test_replans_with_their_latencies(events, replans):
    assert replans_of(events) == replans


@pytest.mark.parametrize(("voxels", "here", "want"), [
    ([], (0, 0, -2), math.nan),
    ([(0, 0, -0.05), (3, 0, -0.15)], (0, 0, -2), math.nan),  # the ground only
    ([(0, 0, -0.05), (3, 0, -2), (0, 4, -2)], (0, 0, -2), 3.0),
    ([(1, 1, -3)], (0, 0, -2), math.sqrt(3)),
])
def test_clearance_to_the_map_leaves_the_ground_out(voxels, here, want):
    got = nearest_clearance(np.array(voxels, float).reshape(-1, 3), here, 0.3)
    assert (math.isnan(got) and math.isnan(want)) or got == pytest.approx(want)


class _Map:
    def __init__(self, centres):
        self.centres = np.asarray(centres, float)

    def occupied_centres(self):
        return self.centres


class _Pipeline:
    def __init__(self, centres):
        self.map = _Map(centres)


def test_the_map_sampler_samples_every_period_and_keeps_every_voxel_once():
    sampler = MapSampler(0.1, every_s=0.5)
    a = _Pipeline([(2.05, 0.05, -1.05)])
    b = _Pipeline([(2.05, 0.05, -1.05), (0.05, 3.05, -1.05), (0.05, 0.05, -0.05)])
    for t, pipe in [(0.0, a), (0.2, b), (0.5, b), (0.6, a)]:
        sampler(pipe, t, (0.0, 0.0, -1.0))
    sampler(b, 2.0, None)  # no pose yet: nothing
    trace = sampler.trace()
    assert trace.samples[:, 0].tolist() == [0.0, 0.5]
    assert trace.samples[:, 1] == pytest.approx([2.05, 2.05], abs=0.01)
    assert len(trace.occupied_ned) == 2  # the ground voxel left out, the rest once


@pytest.mark.parametrize(("lo", "hi", "ticks"), [
    (0, 10, [0, 2, 4, 6, 8, 10]), (0, 1, [0, 0.2, 0.4, 0.6, 0.8, 1.0]),
    (-3.2, 7.9, [-2.5, 0, 2.5, 5, 7.5]), (5, 5, [5, 5.2, 5.4, 5.6, 5.8, 6.0]),
    (math.nan, 1, []),
])
def test_nice_ticks(lo, hi, ticks):
    assert nice_ticks(lo, hi) == pytest.approx(ticks)


@pytest.mark.parametrize(("states", "landings"), [
    # (armed, on the ground) as the daemon sees them
    ([(False, True), (True, True), (True, False), (False, True), (False, True)], [3]),
    ([(True, False), (False, True), (True, False), (False, True)], [1, 3]),
    # a disarm reported in flight: a landing only once the autopilot says it is down
    ([(True, False), (False, False), (False, False), (False, True)], [3]),
    ([(False, True), (False, True)], []),
])
def test_a_landing_is_an_armed_vehicle_disarmed_on_the_ground(states, landings):
    seen = Landings()
    assert [i for i, s in enumerate(states) if seen.landed(*s)] == landings


def test_the_page_has_every_section_and_fetches_nothing():
    rec = read_flight(_flight_messages(), [_h(2, "hold", "camera lost <b>"), _h(3, "ok")])
    rec.map = MapTrace(0.1, np.array([[5.0, 1.0, -2.0]]), np.array([[2.0, 1.0, 0, 0, -2]]))
    page = render_page(rec, figures(rec), "test <flight>")
    for ident in ("summary", "track", "altitude-speed", "health", "replans", "clearance",
                  "mission", "statustext", "report-data"):
        assert f'id="{ident}"' in page
    assert "camera lost &lt;b&gt;" in page and "test &lt;flight&gt;" in page
    assert not re.search(r"https?:|//[a-z]|\ssrc=|<link|@import", page)
    assert page.count("<svg") == 5


def test_the_plan_draws_one_square_per_column_at_its_highest():
    voxels = np.array([[1.05, 2.05, -0.55], [1.05, 2.05, -1.95], [1.05, 2.05, -1.05],
                       [1.15, 2.05, -0.45]])
    assert top_columns(voxels, 0.1) == pytest.approx(np.array([[1.05, 2.05, 1.95],
                                                            [1.15, 2.05, 0.45]]))


def test_events_read_back_in_order_skipping_a_half_written_last_line(tmp_path):
    events = EventsFile(tmp_path, clock=lambda: 7.5)
    events.on_health(1.0, "hold", ("camera lost 0.31 s", "map stale 5.0 s"))
    events.on_replan_flown(0.12)
    events.close()
    with open(tmp_path / EVENTS, "a") as f:
        f.write('{"t_s": 9.0, "kind": "br')  # the crash came mid-line
    assert read_events(tmp_path) == [
        {"t_s": 1.0, "kind": "health", "action": "hold",
         "reasons": ["camera lost 0.31 s", "map stale 5.0 s"]},
        {"t_s": 7.5, "kind": "replan_flown", "latency_s": 0.12}]
    assert read_events(tmp_path / "elsewhere") == []
