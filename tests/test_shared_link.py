"""The daemon behind a router that shares the autopilot's one link, as README "Sharing the
autopilot link" sets up with mavlink-router (systemd/mavlink-router/main.conf): the
simulator on the router's autopilot endpoint (the TELEM port), avoidd on a Normal endpoint
(the router sends to avoidd's udpin port), MAVProxy as the ground station on a Server
endpoint. MAVProxy uploads the demo mission, selects GUIDED and arms; avoidd flies it.

mavlink-router is in neither Debian 12 nor PyPI, and MAVProxy cannot stand in for it: it
forwards what its `--out` links send only to its master, so a GCS on one output never sees
a companion on another. The router here is a small one in the test, doing what
mavlink-router does with these endpoints: every datagram from one endpoint goes to all the
others (mavlink-router narrows a targeted message to the endpoints that have seen its target;
that only saves bandwidth), a Normal endpoint sends to its fixed address, a Server endpoint
to whoever last sent to it.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import threading
from pathlib import Path

import pytest
from test_e2e_udp import BIN, MAVPROXY, Process, StatusListener, _wait_track, start_mission

from avoidd.sim.ports import free_port

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed"),
]

ROOT = Path(__file__).resolve().parents[1]
ROUTER_CONF = ROOT / "systemd" / "mavlink-router" / "main.conf"


class Router:
    """UDP endpoints, each `("server", port)` (bound; sends to its last sender) or
    `("normal", port)` (sends to 127.0.0.1:port from a socket of its own)."""

    def __init__(self, endpoints: list[tuple[str, int]]) -> None:
        self._selector = selectors.DefaultSelector()
        self._socks: list[socket.socket] = []
        self._servers: set[int] = set()
        self._peers: list[tuple[str, int] | None] = []
        for i, (mode, port) in enumerate(endpoints):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", port if mode == "server" else 0))
            self._socks.append(sock)
            self._peers.append(None if mode == "server" else ("127.0.0.1", port))
            if mode == "server":
                self._servers.add(i)
            self._selector.register(sock, selectors.EVENT_READ, i)
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            for key, _ in self._selector.select(0.1):
                source = key.data
                try:
                    data, sender = self._socks[source].recvfrom(65536)
                except OSError:
                    continue
                if source in self._servers:
                    self._peers[source] = sender
                for i, peer in enumerate(self._peers):
                    if i != source and peer is not None:
                        with contextlib.suppress(OSError):  # nobody there yet: dropped
                            self._socks[i].sendto(data, peer)

    def close(self) -> None:
        self._running = False
        self._thread.join(1.0)
        for sock in self._socks:
            sock.close()


def _conf_ports() -> dict[str, tuple[str, int]]:
    """The shipped main.conf's UDP endpoints: name -> (mode, port)."""
    ends: dict[str, tuple[str, int]] = {}
    name = None
    values: dict[str, str] = {}
    for line in [*ROUTER_CONF.read_text().splitlines(), "[end]"]:
        line = line.strip()
        if line.startswith("["):
            if name is not None:
                ends[name] = (values["mode"].lower(), int(values["port"]))
            kind, _, rest = line[1:-1].partition(" ")
            name, values = (rest, {}) if kind.lower() == "udpendpoint" else (None, {})
        elif "=" in line and not line.startswith("#") and name is not None:
            key, _, value = line.partition("=")
            values[key.strip().lower()] = value.strip()
    return ends


def test_the_shipped_router_config_matches_the_shipped_avoidd_config():
    import yaml

    ends = _conf_ports()
    url = yaml.safe_load((ROOT / "config.yaml").read_text())["link"]["url"]
    assert ends["avoidd"] == ("normal", int(url.rsplit(":", 1)[1])), (ends, url)
    assert url.startswith("udpin:127.0.0.1:")
    assert ends["gcs"][0] == "server"


def test_the_daemon_flies_the_demo_behind_a_router_and_the_gcs_sees_it(tmp_path):
    autopilot_port, daemon_port, gcs_port = free_port(), free_port(), free_port()
    track_path = tmp_path / "track.jsonl"
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{daemon_port}\n"
                      "mission:\n  refresh_interval_s: 1.0\n"
                      "camera:\n  source: none\nplanning:\n  planner: straight_line\n"
                      "recording:\n  flight_logs: false\n")
    router = Router([("server", autopilot_port), ("normal", daemon_port),
                     ("server", gcs_port)])
    tap = StatusListener()
    procs: list[Process] = []
    try:
        procs.append(Process("avoidd sim", [
            str(BIN / "avoidd"), "sim", "--tcp-port", "0",
            "--udp-out", f"127.0.0.1:{autopilot_port}", "--ekf-ready-s", "2",
            "--track", str(track_path)], cwd=ROOT))
        procs.append(Process("avoidd run", [str(BIN / "avoidd"), "run", "--config",
                                            str(config)], cwd=ROOT))
        gcs = Process("mavproxy", [MAVPROXY, f"--master=udpout:127.0.0.1:{gcs_port}",
                                   f"--out=udpout:127.0.0.1:{tap.port}", "--no-state",
                                   "--nowait"], stdin=True, cwd=tmp_path)
        procs.append(gcs)
        start_mission(gcs, tap, track_path)
        tap.wait_for("avoidd: mission finished", 150)
        track = _wait_track(track_path, lambda t: t[-1].landed and not t[-1].armed, 30,
                            "landing")
    finally:
        for p in reversed(procs):
            p.stop()
        tap.close()
        router.close()
    assert track[-1].landed and not track[-1].armed
    assert tap.heartbeats > 10  # avoidd's HEARTBEAT reached the GCS through the router
    assert any("avoidd: item 2 reached" in t for t in tap.texts), tap.texts
