"""MAVProxy's `wp load FILE` (QGC WPL 110, as Mission Planner saves it) against the simulator.

Real processes over real UDP on 127.0.0.1: `python -m avoidd.sim.cli --udp-out` and
`mavproxy.py --master=udpin:...`. The command is fed on MAVProxy's stdin only after it prints
`online system 1` (with --cmd at start-up it races its own mission download). The stored
mission is then downloaded over the simulator's TCP port and compared with the file.
"""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from avoidd.mavlink.codec import Codec
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim.ports import free_port

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="mavproxy.py not installed"),
]

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t45.0628000\t7.6590000\t240.000000\t1
1\t0\t3\t22\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t10.000000\t1
2\t0\t3\t16\t2.000000\t0.000000\t0.000000\t0.000000\t45.0630123\t7.6592456\t10.000000\t1
3\t0\t3\t178\t1.000000\t3.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
4\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t45.0632000\t7.6590000\t15.000000\t1
5\t0\t3\t20\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
"""



class _Lines:
    """Collects a process's output lines from a thread, so waiting can be bounded."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            self._q.put(line.rstrip("\n"))

    def wait_for(self, text: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not any(text in line for line in self.lines):
            left = end - time.monotonic()
            if left <= 0:
                return False
            try:
                self.lines.append(self._q.get(timeout=left))
            except queue.Empty:
                return False
        return True


def _download_over_tcp(port: int, timeout_s: float = 10.0) -> list[MissionItem]:
    codec = Codec(255, 190)
    items: dict[int, MissionItem] = {}
    count = None
    with socket.create_connection(("127.0.0.1", port), timeout=1.0) as sock:
        sock.sendall(codec.encode(codec.mav.mission_request_list_encode(1, 1, 0)))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and (count is None or len(items) < count):
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            for msg in codec.decode(data):
                if msg.get_type() == "MISSION_COUNT" and count is None:
                    count = msg.count
                    for seq in range(count):
                        sock.sendall(codec.encode(codec.mav.mission_request_int_encode(
                            1, 1, seq, 0)))
                elif msg.get_type() == "MISSION_ITEM_INT":
                    items[msg.seq] = MissionItem.from_msg(msg)
    assert count is not None and len(items) == count, "mission download over TCP failed"
    return [items[i] for i in range(count)]


def test_mavproxy_wp_load(tmp_path: Path) -> None:
    udp_port = free_port(socket.SOCK_DGRAM)
    tcp_port = free_port(socket.SOCK_STREAM)
    wpl = tmp_path / "mission.waypoints"
    wpl.write_text(WPL)
    env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(tmp_path))
    sim = subprocess.Popen(
        [sys.executable, "-m", "avoidd.sim.cli", "--tcp-port", str(tcp_port),
         "--udp-out", f"127.0.0.1:{udp_port}", "--ekf-ready-s", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    mavproxy = subprocess.Popen(
        [MAVPROXY, f"--master=udpin:127.0.0.1:{udp_port}", "--nodtr",
         "--default-modules=wp,mode"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=tmp_path, env=env)
    out = _Lines(mavproxy)
    try:
        assert out.wait_for("online system 1", 20.0), "\n".join(out.lines)
        time.sleep(1.0)  # let MAVProxy's own mission fetch on connect finish
        mavproxy.stdin.write(f"wp load {wpl}\n")
        mavproxy.stdin.flush()
        assert out.wait_for("Sent all 6 waypoints", 15.0), "\n".join(out.lines)
        assert out.wait_for("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 5.0), "\n".join(out.lines)
        mavproxy.stdin.write("mode guided\n")
        mavproxy.stdin.flush()
        assert out.wait_for("Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", 5.0), "\n".join(out.lines)
        assert out.wait_for("GUIDED>", 5.0)

        stored = _download_over_tcp(tcp_port)
        rows = [line.split("\t") for line in WPL.splitlines()[1:]]
        assert len(stored) == len(rows)
        for item, row in zip(stored[1:], rows[1:], strict=True):
            seq, _cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt, auto = row
            assert (item.seq, item.frame, item.command, item.autocontinue) == \
                   (int(seq), int(frame), int(cmd), int(auto))
            assert (item.param1, item.param2, item.param3, item.param4) == \
                   (float(p1), float(p2), float(p3), float(p4))
            assert abs(item.x - float(lat) * 1e7) <= 1 and abs(item.y - float(lon) * 1e7) <= 1
            assert item.z == pytest.approx(float(alt))
        assert (stored[0].x, stored[0].y) == (450628000, 76590000)  # home
    finally:
        if mavproxy.poll() is None:
            with contextlib.suppress(OSError):  # MAVProxy may already be gone
                mavproxy.stdin.write("exit\n")
                mavproxy.stdin.flush()
            try:
                mavproxy.wait(5.0)
            except subprocess.TimeoutExpired:
                mavproxy.kill()
                mavproxy.wait()
        sim.send_signal(signal.SIGINT)
        try:
            sim_rc = sim.wait(5.0)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()
            sim_rc = None
    assert sim_rc == 0, sim.stdout.read()

