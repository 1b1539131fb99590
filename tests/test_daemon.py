"""The daemon process as systemd sees it: READY once the autopilot is heard, WATCHDOG only
while the setpoint loop runs, STOPPING and a clean exit on SIGTERM, exit 2 on a bad config."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from avoidd.app import Daemon
from avoidd.config import default_config
from avoidd.mavlink.link_url import parse_link_url
from avoidd.mavlink.transport import Link
from avoidd.sim.ports import free_port
from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.realtime

BIN = Path(sys.executable).parent



def _notify_socket(tmp_path: Path) -> tuple[socket.socket, str]:
    path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(0.2)
    return sock, path


def _collect(sock: socket.socket, seconds: float) -> list[str]:
    end, got = time.monotonic() + seconds, []
    while time.monotonic() < end:
        with contextlib.suppress(TimeoutError):
            got.append(sock.recv(4096).decode())
    return got


def test_ready_watchdog_and_stopping_from_the_real_process(tmp_path):
    sock, path = _notify_socket(tmp_path)
    port = free_port()
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{port}\n")
    env = dict(os.environ, NOTIFY_SOCKET=path, WATCHDOG_USEC="400000")
    sim = subprocess.Popen([str(BIN / "avoidd"), "sim", "--tcp-port", "0",
                            "--udp-out", f"127.0.0.1:{port}"], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    daemon = subprocess.Popen([str(BIN / "avoidd"), "run", "--config", str(config)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        got: list[str] = []
        end = time.monotonic() + 20.0
        while not any(m.startswith("READY=1") for m in got) and time.monotonic() < end:
            got += _collect(sock, 0.2)
        ready = [m for m in got if m.startswith("READY=1")]
        assert ready and "autopilot connected" in ready[0]
        after_ready = got[got.index(ready[0]) + 1:] + _collect(sock, 2.0)
        assert after_ready.count("WATCHDOG=1") >= 5  # every 0.2 s
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(10) == 0
        assert any(m.startswith("STOPPING=1") for m in _collect(sock, 0.5))
    finally:
        for p in (daemon, sim):
            if p.poll() is None:
                p.kill()
                p.wait()
        sock.close()


class _SilentLink(Link):
    """A link that never hears anything: enough to run the daemon's loops."""

    async def open(self) -> None:
        pass

    def send(self, data: bytes) -> None:
        pass


class _RecordingNotifier(Notifier):
    def __init__(self) -> None:
        super().__init__(None)
        self.pings: list[float] = []
        self.ready_calls = 0

    @property
    def watchdog_interval_s(self) -> float:
        return 0.1

    def watchdog(self) -> None:
        self.pings.append(time.monotonic())

    def ready(self, status: str | None = None) -> None:
        self.ready_calls += 1


class _StallingDaemon(Daemon):
    """The setpoint loop hangs (awaiting something that never comes) after a few ticks."""

    stalled_at: float = 0.0

    async def _tick_loop(self) -> None:
        for _ in range(10):
            self.companion.poll(self.clock.now())
            await asyncio.sleep(0.05)
        self.stalled_at = time.monotonic()
        await asyncio.Event().wait()


def test_watchdog_pings_stop_when_the_setpoint_loop_stalls():
    notifier = _RecordingNotifier()
    link = _SilentLink(parse_link_url("udpin:127.0.0.1:9"))
    daemon = _StallingDaemon(default_config(), link=link, notifier=notifier)

    async def scenario() -> None:
        task = asyncio.create_task(daemon.run())
        await asyncio.sleep(3.0)
        daemon.stop_requested.set()
        await task

    asyncio.run(scenario())
    assert len(notifier.pings) >= 3  # pinged while the loop ran
    # Then silent once the loop had not run for 1 s, although the event loop was alive.
    assert max(notifier.pings) <= daemon.stalled_at + 1.0 + 0.15
    assert notifier.ready_calls == 0  # never heard an autopilot, so never READY


def test_bad_config_exits_2_naming_the_key(tmp_path):
    config = tmp_path / "config.yaml"
    config.write_text("guidance:\n  setpoint_rate_hz: 500\n")
    result = subprocess.run([str(BIN / "avoidd"), "run", "--config", str(config)],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert "guidance.setpoint_rate_hz" in result.stderr
    assert "500" in result.stderr


def _alive(procs) -> list:
    """Those of `procs` still running (a zombie has exited: only its reaping is left)."""
    import psutil

    out = []
    for p in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
    return out


def test_kill_9_of_the_daemon_takes_every_child_with_it_within_a_second(tmp_path):
    psutil = pytest.importorskip("psutil")
    port, camera_socket = free_port(), tmp_path / "camera.sock"
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{port}\n"
                      f"camera:\n  source: sim\n  sim_socket: {camera_socket}\n")
    world = Path(__file__).resolve().parents[1] / "worlds" / "single_obstacle.yaml"
    sim = subprocess.Popen([str(BIN / "avoidd"), "sim", "--tcp-port", "0", "--udp-out",
                            f"127.0.0.1:{port}", "--world", str(world), "--camera-socket",
                            str(camera_socket), "--camera-resolution", "640x360"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    daemon = subprocess.Popen([str(BIN / "avoidd"), "run", "--config", str(config)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: list = []
    try:
        names: set[str] = set()
        end = time.monotonic() + 30.0
        while time.monotonic() < end:  # perception, planner and the resource tracker
            children = psutil.Process(daemon.pid).children(recursive=True)
            names = {" ".join(c.cmdline()) for c in _alive(children)}
            if len(children) >= 3 and any("resource_tracker" in n for n in names):
                break
            time.sleep(0.2)
        assert len(children) >= 3, names
        time.sleep(6.0)  # connected, frames mapped, the planner at work
        children = psutil.Process(daemon.pid).children(recursive=True)
        # Stalled first (as on a starved CPU): what the children send meanwhile fills the
        # pipes nobody reads, so a child that leaves normally would hang in its queues' exit.
        daemon.send_signal(signal.SIGSTOP)
        time.sleep(3.0)
        daemon.kill()
        daemon.wait(5)
        time.sleep(1.5)
        assert not _alive(children), [" ".join(p.cmdline()) for p in _alive(children)]
    finally:
        for p in _alive(children):
            p.kill()
        for p in (daemon, sim):
            if p.poll() is None:
                p.kill()
                p.wait()


def test_kill_9_of_the_simulator_takes_its_camera_renderer_with_it(tmp_path):
    psutil = pytest.importorskip("psutil")
    world = Path(__file__).resolve().parents[1] / "worlds" / "single_obstacle.yaml"
    sim = subprocess.Popen([str(BIN / "avoidd"), "sim", "--tcp-port", "0", "--world",
                            str(world), "--camera-socket", str(tmp_path / "camera.sock"),
                            "--camera-resolution", "640x360"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: list = []
    try:
        end = time.monotonic() + 30.0
        while len(children) < 2 and time.monotonic() < end:  # the renderer and the tracker
            children = _alive(psutil.Process(sim.pid).children(recursive=True))
            time.sleep(0.2)
        assert len(children) >= 2
        sim.kill()
        sim.wait(5)
        time.sleep(1.5)
        assert not _alive(children), [" ".join(p.cmdline()) for p in _alive(children)]
    finally:
        for p in _alive(children):
            p.kill()
        if sim.poll() is None:
            sim.kill()
            sim.wait()
