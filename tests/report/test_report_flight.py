"""`avoidd report` on a recorded flight: a short mission flown in memory past a box (the
simulated D435, the real perception and planner), with the camera lost for a moment on the
way, recorded as `avoidd record` records, then reported. The page is checked against the
flight itself: its sections, its numbers, and that it fetches nothing."""

from __future__ import annotations

import html
import json
import re
import shutil
from html.parser import HTMLParser

import numpy as np
import pytest

from avoidd.cli import main as cli_main
from avoidd.config import default_config
from avoidd.geo import GeoPoint, ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.report.events import read_events
from avoidd.report.main import write_report
from avoidd.sensing.recording import FRAMES_INDEX
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import clearance
from avoidd.sim.in_memory import Flight, make_flight
from avoidd.sim.recorded import FlightRecording
from avoidd.sim.report_truth import true_clearance
from avoidd.sim.world import load_world

HOME = GeoPoint(45.0628, 7.6590, 240.0)
WORLD = f"""name: report test
home: {{lat_deg: {HOME.lat_deg}, lon_deg: {HOME.lon_deg}, alt_m: {HOME.alt_m}}}
floor: true
obstacles:
  - {{type: box, center_ned: [5.0, 0.0, -1.0], size_m: [1.0, 2.0, 2.0], yaw_deg: 0}}
"""
DROP_AT_S, DROP_FOR_S = 3.0, 0.8  # after arming: the camera delivers nothing for a moment


def _items() -> list[MissionItem]:
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    goal = ned_to_geo(HOME, 10.0, 0.0, 0.0)
    return [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                        x=round(HOME.lat_deg * 1e7), y=round(HOME.lon_deg * 1e7), z=HOME.alt_m),
            MissionItem(1, rel, mavlink.MAV_CMD_NAV_TAKEOFF, z=1.5),
            MissionItem(2, rel, mavlink.MAV_CMD_NAV_WAYPOINT, x=round(goal.lat_deg * 1e7),
                        y=round(goal.lon_deg * 1e7), z=1.5),
            MissionItem(3, rel, mavlink.MAV_CMD_NAV_LAND)]


def _drop_camera_once(flight: Flight):
    onboard, armed_at = flight.onboard, []

    def tick(now: float) -> None:
        if flight.sim.truth.armed and not armed_at:
            armed_at.append(now)
        if armed_at:
            late = now - armed_at[0]
            onboard.fault = "drop" if DROP_AT_S <= late < DROP_AT_S + DROP_FOR_S else None

    flight.harness.add_ticker(tick)


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids, self.tags, self.urls = set(), [], []
        self.data: dict | None = None
        self._in_data = False

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        self.urls += [v for k, v in attrs.items() if k in ("src", "href") and v]
        self._in_data = attrs.get("id") == "report-data"

    def handle_data(self, data):
        if self._in_data:
            self.data = json.loads(data)
            self._in_data = False


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The flight and its recording folder, flown once for the module (about a minute)."""
    tmp = tmp_path_factory.mktemp("report")
    (tmp / "world.yaml").write_text(WORLD)
    world = load_world(tmp / "world.yaml")
    flight = make_flight(world=world)
    recording = FlightRecording(flight, tmp / "flight")
    _drop_camera_once(flight)
    flight.upload(_items())
    flight.start()
    flight.fly_to_end(120)
    recording.close()
    return flight, world, tmp


@pytest.fixture(scope="module")
def reported(recorded):
    flight, world, tmp = recorded
    half = airframe_half_m(default_config())
    truths = []

    def truth(rec):
        truths.append(true_clearance(rec, world, half))
        return truths[-1]

    path = write_report(tmp / "flight", default_config(), true_clearance=truth)
    page = path.read_text("utf-8")
    parsed = _Page()
    parsed.feed(page)
    return flight, world, page, parsed, truths[0]


def test_the_page_has_every_section_and_fetches_nothing(reported):
    _, _, page, parsed, _ = reported
    assert {"summary", "track", "altitude-speed", "health", "replans", "clearance",
            "mission", "statustext"} <= parsed.ids
    assert parsed.tags.count("svg") == 5
    assert parsed.urls == []  # no script, style sheet, font or image from anywhere
    assert "link" not in parsed.tags and "img" not in parsed.tags
    assert not re.search(r"https?:|url\(|@import", page)
    assert len(page) < 1_000_000


def test_the_numbers_are_the_flights(reported):
    flight, world, page, parsed, truth = reported
    data = parsed.data
    log = flight.log
    assert data["flights"] == 1
    assert data["replans"] == log.replans >= 1  # the box is in the way
    flown = [lat for lat in data["replan_latencies_s"] if lat is not None]
    assert flown == pytest.approx(log.latencies_s)
    assert data["brakes"] == len(log.brake_latencies_s)
    assert data["failures"] == log.failures
    # the camera loss held the vehicle, and the page names the cause
    held = [h for h in log.health if h[1] == "hold" and any("camera" in r for r in h[2])]
    assert held and data["holds"] >= 1
    assert "camera lost" in page
    true_track = np.array([(s.north_m, s.east_m, s.down_m) for s in flight.sim.track
                           if not s.landed])
    true_m = float(np.linalg.norm(np.diff(true_track, axis=0), axis=1).sum())
    assert data["distance_m"] == pytest.approx(true_m, rel=0.05)
    items = {i["seq"]: i for i in data["items"]}
    goal = np.array([10.0, 0.0, -1.5])
    true_miss = float(np.linalg.norm(true_track - goal, axis=1).min())
    assert items[2]["closest_m"] == pytest.approx(true_miss, abs=0.15)
    assert items[2]["closest_m"] < 0.5


def test_the_clearances_match_the_map_and_the_true_world(reported):
    flight, world, _, parsed, truth = reported
    data = parsed.data
    half = airframe_half_m(default_config())
    judged = clearance(flight.sim.track, world, half)
    assert 0.0 < data["true_closest_m"] == pytest.approx(judged.min_m, abs=0.1)
    # the centre's distance to the mapped box: past the airframe's half width, and no more
    # than a metre beyond the true clearance (the box seen to within a few voxels)
    assert half[0] < data["map_closest_m"] < judged.min_m + half[0] + 1.0
    assert truth[:, 1].min() == pytest.approx(data["true_closest_m"])


def test_the_statustexts_are_those_avoidd_sent(reported):
    flight, _, page, _, _ = reported
    texts = [html.unescape(t) for t in
             re.findall(r"<td>avoidd</td><td>\w+</td><td>(.*?)</td>", page)]
    assert "avoidd: mission finished" in texts
    assert set(texts) <= set(flight.texts())  # the ground station got each of them


def test_the_events_are_in_the_recording(recorded):
    _, _, tmp = recorded
    kinds = {e["kind"] for e in read_events(tmp / "flight")}
    assert {"path", "replan_flown", "brake", "health"} <= kinds


def test_the_command_line_reports_a_recording_without_frames(recorded, tmp_path, capsys):
    """The tlog and events alone (a recording with no camera): a page without the map."""
    _, _, tmp = recorded
    folder = tmp_path / "no-frames"
    folder.mkdir()
    for name in ("mavlink.tlog", "mavlink.json", "events.jsonl"):
        shutil.copy(tmp / "flight" / name, folder / name)
    out = tmp_path / "page.html"
    assert cli_main(["report", str(folder), "--out", str(out),
                     "--world", str(tmp / "world.yaml")]) == 0
    page = out.read_text()
    assert "No map: the recording holds no depth frames." in page
    assert "Closest to the true world" in page
    assert not (folder / FRAMES_INDEX).exists() and capsys.readouterr().out.startswith("wrote")


@pytest.mark.parametrize(("args", "problem"), [
    (["report", "{tmp}/nowhere"], "holds no mavlink.tlog"),
    (["report", "{tmp}", "--world", "{tmp}/missing.yaml"], "cannot read world file"),
])
def test_the_command_line_says_what_is_wrong_in_one_line(tmp_path, capsys, args, problem):
    argv = [a.format(tmp=tmp_path) for a in args]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert problem in err and len(err.strip().splitlines()) == 1



def test_a_recording_that_never_heard_the_autopilot_still_gets_a_page(tmp_path):
    folder = tmp_path / "silent"
    folder.mkdir()
    (folder / "mavlink.tlog").write_bytes(b"")
    page = write_report(folder, default_config()).read_text()
    assert 'id="summary"' in page and "no mission download in the recording" in page
    assert "The recording has no events.jsonl" in page
