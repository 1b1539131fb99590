"""Floods on the daemon's link: do setpoints keep their rate at the autopilot?

Run: .venv/bin/python bench/link_flood.py [--quick] [--seconds S]

Real processes over loopback UDP: `avoidd sim` (the autopilot, writing its track with the
count of setpoints it received), `avoidd run` (the daemon, udpin), and this script as the
ground station (uploads a long back-and-forth mission, selects GUIDED, arms) and, from a
separate process and another address, the attacker: first 10 MB of random bytes as fast as
the socket takes them (1400-byte datagrams), then 5,000 random datagrams a second for
`--seconds` (60; `--quick`: 10). A calm phase of the same length before the floods is the
baseline.

Measured per phase from the autopilot's track (10 Hz, so gaps resolve to 0.1 s): the
setpoints received against the daemon's nominal rate (guidance.setpoint_rate_hz), the longest
gap between two samples that both saw the count rise, and from the daemon's log the link
losses and failsafe holds. The last line is one JSON object: setpoints_received_fraction
(the worst flood phase's), max_setpoint_gap_s, link_lost_events, failsafes, and per phase.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidd.config import default_config  # noqa: E402
from avoidd.geo import GeoPoint, ned_to_geo  # noqa: E402
from avoidd.mavlink.codec import mavlink  # noqa: E402
from avoidd.mavlink.copter import CopterMode  # noqa: E402
from avoidd.mavlink.mission_items import MissionItem  # noqa: E402
from avoidd.sim.gcs import GroundStation  # noqa: E402
from avoidd.sim.options import SimOptions  # noqa: E402
from avoidd.sim.ports import free_port  # noqa: E402
from avoidd.sim.track import read_track  # noqa: E402

BIN = Path(sys.executable).parent
RATE_HZ = default_config().guidance.setpoint_rate_hz
JUNK_BYTES = 10_000_000
JUNK_DATAGRAM = 1400
FLOOD_PER_S = 5000
FLOOD_DATAGRAM = 300


def _mission(home: GeoPoint, legs: int) -> list[MissionItem]:
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                         x=round(home.lat_deg * 1e7), y=round(home.lon_deg * 1e7),
                         z=home.alt_m),
             MissionItem(1, rel, mavlink.MAV_CMD_NAV_TAKEOFF, z=5.0)]
    for leg in range(legs):
        geo = ned_to_geo(home, 40.0 if leg % 2 == 0 else 0.0, 0.0, 0.0)
        items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_WAYPOINT,
                                 x=round(geo.lat_deg * 1e7), y=round(geo.lon_deg * 1e7),
                                 z=5.0))
    items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_LAND))
    return items


def _flood(port: int, seconds: float, ready: multiprocessing.Event,
           marks: multiprocessing.Queue) -> None:
    """The attacker, in its own process and socket: the 10 MB burst, then the datagram flood."""
    ready.wait()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    target = ("127.0.0.1", port)
    junk = os.urandom(JUNK_BYTES)
    marks.put(("burst", time.time()))
    for i in range(0, JUNK_BYTES, JUNK_DATAGRAM):
        with contextlib.suppress(OSError):  # a full buffer: line rate reached
            sock.sendto(junk[i:i + JUNK_DATAGRAM], target)
    marks.put(("burst_end", time.time()))
    time.sleep(2.0)
    marks.put(("flood", time.time()))
    start = time.monotonic()
    sent = 0
    while (elapsed := time.monotonic() - start) < seconds:
        due = int(elapsed * FLOOD_PER_S)
        while sent < due:
            offset = (sent * 97) % (JUNK_BYTES - FLOOD_DATAGRAM)
            with contextlib.suppress(OSError):
                sock.sendto(junk[offset:offset + FLOOD_DATAGRAM], target)
            sent += 1
        time.sleep(0.001)
    marks.put(("flood_end", time.time()))
    marks.put(("sent", sent))


class _Gcs:
    """The pilot over its own UDP port, which the simulator sends to."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.port = self.sock.getsockname()[1]
        self.gcs = GroundStation()
        self.sim_addr: tuple | None = None
        self.lock = threading.RLock()
        self.running = True
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self) -> None:
        while self.running:
            try:
                data, self.sim_addr = self.sock.recvfrom(65536)
                with self.lock:
                    self.gcs.receive(data, time.monotonic())
            except (TimeoutError, OSError):
                pass
            with self.lock:
                out = self.gcs.poll(time.monotonic())
            if out and self.sim_addr is not None:
                self.sock.sendto(out, self.sim_addr)

    def call(self, fn, *args) -> None:
        with self.lock:
            fn(*args, time.monotonic())

    def texts(self) -> list[str]:
        with self.lock:
            return [t[4] for t in self.gcs.statustexts if t[2] == 196]

    def wait(self, done, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                if done():
                    return
            time.sleep(0.05)
        raise SystemExit(f"link_flood: timed out waiting for {what}; avoidd said {self.texts()}")


def _phase(track, start: float, end: float) -> dict:
    """Setpoints the autopilot received between two wall times (track t_s is sim time,
    which runs at wall rate from the first sample)."""
    inside = [s for s in track if start <= s.t_s <= end]
    if len(inside) < 2:
        return {"fraction": 0.0, "max_gap_s": end - start}
    got = inside[-1].setpoints_received - inside[0].setpoints_received
    span = inside[-1].t_s - inside[0].t_s
    gap, last_rise = 0.0, inside[0].t_s
    for prev, cur in zip(inside, inside[1:]):
        if cur.setpoints_received > prev.setpoints_received:
            gap = max(gap, cur.t_s - last_rise)
            last_rise = cur.t_s
    gap = max(gap, inside[-1].t_s - last_rise)
    return {"fraction": round(got / (RATE_HZ * span), 3), "max_gap_s": round(gap, 2),
            "received": got, "span_s": round(span, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 s phases instead of 60 s")
    parser.add_argument("--seconds", type=float, default=None)
    args = parser.parse_args()
    seconds = args.seconds or (10.0 if args.quick else 60.0)
    tmp = Path(tempfile.mkdtemp(prefix="link_flood"))
    daemon_port = free_port()
    track_path = tmp / "track.jsonl"
    config = tmp / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{daemon_port}\n"
                      "camera:\n  source: none\nplanning:\n  planner: straight_line\n")
    gcs = _Gcs()
    sim = subprocess.Popen([str(BIN / "avoidd"), "sim", "--tcp-port", "0",
                            "--udp-out", f"127.0.0.1:{daemon_port}",
                            "--udp-out", f"127.0.0.1:{gcs.port}", "--ekf-ready-s", "2",
                            "--track", str(track_path)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log_path = tmp / "daemon.log"
    with log_path.open("w") as log_file:
        daemon = subprocess.Popen([str(BIN / "avoidd"), "run", "--config", str(config)],
                                  stdout=log_file, stderr=subprocess.STDOUT)
    ready, marks = multiprocessing.Event(), multiprocessing.Queue()
    flooder = multiprocessing.Process(target=_flood, args=(daemon_port, seconds, ready, marks))
    flooder.start()
    try:
        g = gcs.gcs
        gcs.wait(lambda: g.vehicle_mode is not None, 30, "the simulator")
        home = SimOptions().home
        flight_s = 3 * seconds + 20
        gcs.call(g.upload_mission, _mission(home, legs=int(flight_s / 14) + 2))
        gcs.wait(lambda: g.upload_state != "in_progress", 30, "the mission upload")
        gcs.wait(lambda: any("mission loaded" in t for t in gcs.texts()), 30, "mission loaded")
        gcs.call(g.set_mode, CopterMode.GUIDED)
        gcs.wait(lambda: g.vehicle_mode == CopterMode.GUIDED, 10, "GUIDED")
        end = time.monotonic() + 30
        while not g.vehicle_armed:
            if time.monotonic() > end:
                raise SystemExit("link_flood: the vehicle never armed")
            gcs.call(g.arm)
            time.sleep(1.0)
        time.sleep(8.0)  # take-off under way, streaming
        # Sim time (the track's t_s) against wall time, to 0.1 s (the track's period).
        offset = time.time() - list(read_track(track_path))[-1].t_s
        calm = (time.time(), time.time() + seconds)
        time.sleep(seconds)
        ready.set()
        flooder.join(seconds + 120)
        time.sleep(1.0)
        got = {}
        while not marks.empty():
            key, value = marks.get()
            got[key] = value
    finally:
        for p in (daemon, sim):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        if flooder.is_alive():
            flooder.kill()
        gcs.running = False
    track = list(read_track(track_path))

    def window(a: float, b: float) -> dict:
        return _phase(track, a - offset, b - offset)

    phases = {"calm": window(*calm),
              "burst_10MB": window(got["burst"], got["burst_end"] + 2.0),
              "flood_5000_per_s": window(got["flood"], got["flood_end"])}
    text = log_path.read_text()
    link_lost = text.count("link lost")
    failsafes = sum(1 for t in gcs.texts() if "hold" in t.lower() and "fail" in t.lower())
    floods = [phases["burst_10MB"], phases["flood_5000_per_s"]]
    for name, p in phases.items():
        print(f"{name:18s} setpoints {p['fraction']:.3f} of nominal, max gap "
              f"{p['max_gap_s']:.2f} s")
    print(f"10 MB burst took {got['burst_end'] - got['burst']:.2f} s; flood sent "
          f"{got.get('sent', 0)} datagrams; daemon: {link_lost} link losses")
    print(json.dumps({
        "setpoints_received_fraction": min(p["fraction"] for p in floods),
        "max_setpoint_gap_s": max(p["max_gap_s"] for p in floods),
        "link_lost_events": link_lost,
        "failsafes": failsafes,
        "phases": phases,
        "texts": [t for t in gcs.texts() if "avoidd" in t][-12:],
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
