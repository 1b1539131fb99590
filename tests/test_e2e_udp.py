"""End to end over loopback UDP, as an integrator would run it: `avoidd sim`, `avoidd run` and
MAVProxy (a real GCS) as three processes. MAVProxy uploads a QGC WPL 110 mission with
`wp load`, selects GUIDED and arms; the daemon flies it. Mid-flight the pilot selects LOITER,
then GUIDED again, and re-uploads the mission with a waypoint moved.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import shutil
import socket
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from avoidd.mavlink.codec import Codec
from avoidd.mavlink.copter import CopterMode
from avoidd.mission.wpl import read_wpl, write_wpl
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.processes import Process
from avoidd.sim.report import summarize
from avoidd.sim.route import mission_route
from avoidd.sim.track import TrackSample, read_track

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "missions" / "demo.waypoints"
MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or \
    shutil.which("mavproxy.py")
BIN = Path(sys.executable).parent

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed"),
]


class StatusListener:
    """Receives what MAVProxy forwards to its `--out` port and keeps avoidd's STATUSTEXTs.

    MAVProxy's console prints STATUSTEXT only from the autopilot component, so the test reads
    the GCS side from MAVProxy's output link instead: what arrives there reached the GCS.
    """

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.texts: list[str] = []
        self.heartbeats = 0  # avoidd's (component 196)
        self._codec = Codec(255, 191)
        self._running = True
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self) -> None:
        while self._running:
            try:
                data = self.sock.recv(65536)
            except OSError:
                continue
            for msg in self._codec.decode(data):
                if msg.get_srcComponent() == 196:
                    self.on_message(msg)

    def on_message(self, msg) -> None:
        """One message from avoidd's component."""
        if msg.get_type() == "STATUSTEXT":
            self.texts.append(msg.text)
        elif msg.get_type() == "HEARTBEAT":
            self.heartbeats += 1

    def wait_for(self, text: str, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(text in t for t in self.texts):
                return
            time.sleep(0.05)
        raise AssertionError(f"GCS never got {text!r}; got {self.texts}")

    def close(self) -> None:
        self._running = False
        self.sock.close()


def _track(path: Path) -> list[TrackSample]:
    return list(read_track(path)) if path.exists() else []


def _wait_track(path: Path, done, timeout_s: float, what: str) -> list[TrackSample]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        track = _track(path)
        if track and done(track):
            return track
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def start_mission(gcs: Process, status, track_path: Path) -> None:
    """As a pilot at MAVProxy does: the demo mission uploaded (and avoidd saying it loaded
    it, through `status`), GUIDED, then arm until the simulator's track says armed."""
    gcs.wait_for("online system 1", 30)
    gcs.send(f"wp load {DEMO}")
    gcs.wait_for("Sent all", 30)
    status.wait_for("avoidd: mission loaded", 30)
    gcs.send("mode guided")
    _wait_track(track_path, lambda t: t[-1].mode == CopterMode.GUIDED, 10, "GUIDED")
    end = time.monotonic() + 30
    while not _track(track_path)[-1].armed:
        assert time.monotonic() < end, "never armed"
        gcs.send("arm throttle")
        time.sleep(1.0)


@dataclasses.dataclass
class Loopback:
    """The processes of one flight over loopback UDP, for a test to drive and to add to."""

    track_path: Path
    run: list[str]  # the daemon's command line, for a test that starts it again
    status: StatusListener
    daemon: Process
    gcs: Process
    procs: list[Process]

    def start(self, name: str, argv: list[str]) -> Process:
        """Starts a process that is stopped with the others when the flight ends."""
        process = Process(name, argv, cwd=ROOT)
        self.procs.append(process)
        return process


@contextlib.contextmanager
def armed_in_guided(tmp: Path, sim_args: Sequence[str] = ()) -> Iterator[Loopback]:
    """`avoidd sim` (with `sim_args`), `avoidd run` and MAVProxy, the demo mission uploaded,
    GUIDED selected and the vehicle armed: where every flight over loopback begins. Stops
    them all on leaving, however the test ends."""
    daemon_port, gcs_port = free_port(), free_port()
    track_path = tmp / "track.jsonl"
    config = tmp / "config.yaml"
    # The MAVLink side over real sockets: no camera here, so the straight-line planner (the
    # demo test flies avoidance through the same processes with the camera).
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{daemon_port}\n"
                      "mission:\n  refresh_interval_s: 1.0\n"
                      "camera:\n  source: none\nplanning:\n  planner: straight_line\n"
                      "recording:\n  flight_logs: false\n")
    run = [str(BIN / "avoidd"), "run", "--config", str(config)]
    procs: list[Process] = []
    status = StatusListener()
    try:
        procs.append(Process("avoidd sim", [str(BIN / "avoidd"), "sim", "--tcp-port", "0",
                                            "--udp-out", f"127.0.0.1:{daemon_port}",
                                            "--udp-out", f"127.0.0.1:{gcs_port}",
                                            "--ekf-ready-s", "2", "--track", str(track_path),
                                            *sim_args], cwd=ROOT))
        daemon = Process("avoidd run", run, cwd=ROOT)
        procs.append(daemon)
        gcs = Process("mavproxy", [MAVPROXY, f"--master=udpin:127.0.0.1:{gcs_port}",
                                   f"--out=udpout:127.0.0.1:{status.port}",
                                   "--no-state", "--nowait"], stdin=True, cwd=tmp)
        procs.append(gcs)
        start_mission(gcs, status, track_path)
        yield Loopback(track_path, run, status, daemon, gcs, procs)
    finally:
        for p in reversed(procs):
            p.stop()
        status.close()


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("e2e")
    items = read_wpl(DEMO)
    moved = list(items)
    moved[6] = dataclasses.replace(items[6], x=items[6].x - 270)  # 3 m further south
    moved_file = tmp / "moved.waypoints"
    write_wpl(moved_file, moved)
    with armed_in_guided(tmp) as rig:
        rig.status.wait_for("avoidd: item 3 reached", 90)
        rig.gcs.send("mode loiter")
        track = _wait_track(rig.track_path, lambda t: t[-1].mode == CopterMode.LOITER, 5,
                            "LOITER")
        switched = next(s.t_s for s in track if s.mode == CopterMode.LOITER)
        time.sleep(3.0)
        paused = _track(rig.track_path)
        rig.gcs.send("mode guided")
        rig.status.wait_for("avoidd: mission resumed", 10)
        rig.gcs.send(f"wp load {moved_file}")
        rig.status.wait_for("avoidd: mission changed", 30)
        _wait_track(rig.track_path, lambda t: t[-1].landed and not t[-1].armed, 120, "landing")
        time.sleep(0.5)
        yield {"track": _track(rig.track_path), "items": items, "moved": moved,
               "switched": switched, "paused": paused, "status": rig.status}


def test_passes_every_waypoint_in_order_and_lands_at_the_last_item(flight):
    points = mission_route(flight["moved"], SimOptions().home)
    track = flight["track"]
    misses = summarize(track, points).waypoint_miss_m[1:-1]
    assert max(misses) < 0.5, misses
    last = track[-1]
    assert last.landed and not last.armed
    land_n, land_e = points[-1][:2]
    assert math.hypot(last.north_m - land_n, last.east_m - land_e) < 0.5


def test_no_setpoints_after_pilot_selects_loiter(flight):
    paused = [s for s in flight["paused"] if s.mode == CopterMode.LOITER]
    at = [s.setpoints_received for s in paused if s.t_s >= flight["switched"] + 0.2]
    assert len(at) >= 20  # three seconds of LOITER were observed
    assert at[0] == at[-1], "setpoints kept arriving after LOITER"


def test_statustexts_reached_the_gcs(flight):
    lines = flight["status"].texts
    for text in ("avoidd: mission loaded", "avoidd: mission started at item 1",
                 "avoidd: paused by pilot (LOITER)", "avoidd: mission resumed",
                 "avoidd: mission changed", "avoidd: item 7: landing", "avoidd: mission finished"):
        assert any(text in line for line in lines), text
