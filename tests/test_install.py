"""The drone's install: a wheel built from this tree, installed without extras into a fresh
venv outside the clone (as `pip install .` on the companion computer does), must give a
daemon that starts, talks to an autopilot and stops cleanly, with no simulator, open3d,
matplotlib or fcl anywhere. `avoidd sim` runs from the test venv, as a real autopilot would be
another program.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tarfile
import threading
import time
from pathlib import Path

import pytest
import yaml

from avoidd.mavlink.copter import CopterMode
from avoidd.mission.wpl import read_wpl
from avoidd.sim.gcs import GroundStation
from avoidd.sim.ports import free_port
from avoidd.sim.processes import UdpPeer

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints"
# Modules the extras bring; the runtime must never import them.
EXTRA_MODULES = ("open3d", "matplotlib", "fcl", "foxglove", "avoidd.sim")


def _env(**extra: str) -> dict[str, str]:
    """The environment of a drone's process: nothing from this clone on the path (a
    PYTHONPATH into the clone would make pip and python see the source tree instead)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return env | extra


def _run(argv: list[str], **kwargs) -> subprocess.CompletedProcess:
    kwargs.setdefault("timeout", 600)
    kwargs.setdefault("env", _env())
    kwargs.setdefault("cwd", "/")
    return subprocess.run(argv, capture_output=True, text=True, **kwargs)


@pytest.fixture(scope="module")
def drone(tmp_path_factory) -> Path:
    """The bin/ folder of a fresh venv holding the wheel and its runtime dependencies only."""
    base = tmp_path_factory.mktemp("drone")
    assert not base.resolve().is_relative_to(ROOT)
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                  str(base / "dist"), str(ROOT)])
    assert built.returncode == 0, built.stderr
    (wheel,) = (base / "dist").glob("avoidd-*.whl")
    made = _run([sys.executable, "-m", "venv", str(base / "venv")])
    assert made.returncode == 0, made.stderr
    pip = [str(base / "venv" / "bin" / "python"), "-m", "pip", "install", "-q"]
    pinned = CONSTRAINTS / f"cp{sys.version_info[0]}{sys.version_info[1]}.txt"
    if pinned.exists():  # as scripts/bootstrap and the README install
        pip += ["-c", str(pinned)]
    installed = _run(pip + [str(wheel)], timeout=1200)
    assert installed.returncode == 0, installed.stderr
    return base / "venv" / "bin"


def _imported(stderr: str) -> set[str]:
    """Module names from `python -X importtime` output."""
    return {m.group(1) for m in re.finditer(r"\|\s+(\S+)$", stderr, re.M)}


def test_the_wheel_installs_no_extra_and_carries_the_files_the_install_needs(drone):
    listed = _run([str(drone / "python"), "-m", "pip", "list", "--format=freeze"]).stdout
    names = {line.split("==")[0].lower() for line in listed.splitlines()}
    assert not names & {"open3d", "matplotlib", "python-fcl"}, names
    data = Path(_run([str(drone / "avoidd"), "--data-dir"]).stdout.strip())
    assert not data.resolve().is_relative_to(ROOT), data
    for name in ("config.yaml", "systemd/avoidd.service", "systemd/avoidd.sysusers.conf",
                 "systemd/mavlink-router/main.conf", "worlds/dense_field.yaml",
                 "missions/dense_field.waypoints"):
        assert (data / name).read_bytes() == (ROOT / name).read_bytes(), name


def test_help_version_and_check_config_work_without_importing_an_extra(drone, tmp_path):
    helped = _run([str(drone / "python"), "-X", "importtime", "-m", "avoidd", "--help"],
                  cwd=tmp_path)
    assert helped.returncode == 0, helped.stderr[-2000:]
    assert "check-config" in helped.stdout and "sim" in helped.stdout
    loaded = _imported(helped.stderr)
    assert "avoidd.cli" in loaded
    assert not {m for m in loaded if m.startswith(EXTRA_MODULES)}, loaded
    version = _run([str(drone / "avoidd"), "--version"])
    assert version.stdout.strip().startswith("avoidd 0."), version
    data = _run([str(drone / "avoidd"), "--data-dir"]).stdout.strip()
    checked = _run([str(drone / "avoidd"), "check-config", f"{data}/config.yaml"])
    assert checked.returncode == 0, checked.stderr
    assert checked.stdout.startswith("OK: ")


@pytest.mark.parametrize("command", ["sim", "demo"])
def test_a_simulator_command_without_its_extra_names_the_extra_and_exits_2(drone, command):
    result = _run([str(drone / "avoidd"), command, "--help"])
    assert result.returncode == 2, result
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1, result.stderr
    assert "pip install 'avoidd[sim]'" in result.stderr


def test_every_runtime_module_imports_without_the_extras(drone):
    """Every module of the package but the simulator's (the demo is one of them) and the live
    view's publisher (the `view` extra's edge) imports on the drone."""
    skip = ("avoidd.sim", "avoidd.__main__", "avoidd.view.publisher")
    modules = sorted(
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in (ROOT / "avoidd").rglob("*.py"))
    modules = [m.removesuffix(".__init__") for m in modules if not m.startswith(skip)]
    code = ("import importlib, sys\n"
            "for m in sys.argv[1:]: importlib.import_module(m)\n"
            "bad = {m.split('.')[0] for m in sys.modules} & {'open3d', 'matplotlib', 'fcl',"
            " 'foxglove'}\n"
            "assert not bad, bad\n")
    result = _run([str(drone / "python"), "-c", code, *modules])
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.mark.timeout(900)
def test_the_installed_daemon_waits_connects_flies_a_mission_and_stops_on_sigterm(
        drone, tmp_path):
    """The shipped config (simulated camera, the sampling planner) but for the ports: the
    daemon from the drone's venv, `avoidd sim` and a ground station from the test venv."""
    port, gcs_port = free_port(), free_port()
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["link"]["url"] = f"udpin:127.0.0.1:{port}"
    socket_path = tmp_path / "camera.sock"
    config["camera"]["sim_socket"] = str(socket_path)
    config["recording"]["folder"] = str(tmp_path / "flights")
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    env = _env(PYTHONUNBUFFERED="1", HOME=str(tmp_path))
    daemon = Output(subprocess.Popen(
        [str(drone / "avoidd"), "run", "--config", "config.yaml", "--log-level", "info"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    sim = gcs = None
    try:
        daemon.wait_for(f"waiting for the autopilot on udpin:127.0.0.1:{port}", 60)
        sim = subprocess.Popen(
            [sys.executable, "-m", "avoidd", "sim", "--tcp-port", "0",
             "--udp-out", f"127.0.0.1:{port}", "--udp-out", f"127.0.0.1:{gcs_port}",
             "--world", str(ROOT / "worlds" / "single_obstacle.yaml"),
             "--camera-socket", str(socket_path)],
            cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        daemon.wait_for("autopilot connected on", 60)
        daemon.wait_for("mission downloaded", 30)
        daemon.wait_for("INFO avoidd.app: perception: ", 60)
        time.sleep(12.0)  # the mission is re-checked and perception reports meanwhile
        on_the_ground = list(daemon.lines)
        gcs = Pilot(gcs_port)
        try:
            gcs.fly(read_wpl(ROOT / "missions" / "single_obstacle.waypoints"), timeout_s=480)
        except AssertionError as err:
            tail = "\n".join(daemon.lines[-40:])
            raise AssertionError(f"{err}\ndaemon's last lines:\n{tail}") from None
        daemon.proc.send_signal(signal.SIGTERM)
        rc = daemon.proc.wait(15)
    finally:
        if gcs is not None:
            gcs.close()
        for proc in (daemon.proc, sim):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    text = daemon.text()
    assert rc == 0, text
    assert "avoidd stopped" in text
    assert len(list((tmp_path / "flights").glob("*.tlog"))) == 1, text  # the flight, logged
    assert "Traceback" not in text and "Error" not in text, text
    # Nothing routine at INFO every few seconds: each INFO message once (digits aside).
    info = [re.sub(r"[\d.]+", "N", line.split(" INFO ", 1)[1]) for line in on_the_ground
            if " INFO " in line]
    assert len(info) == len(set(info)), "\n".join(info)


class Pilot:
    """A ground station on its own thread and UDP port, doing what a pilot does."""

    def __init__(self, port: int) -> None:
        self._gcs = GroundStation(now=time.monotonic())
        self._peer = UdpPeer(self._gcs.receive, self._poll, port)
        self._lock = self._peer.lock

    def _poll(self, now: float) -> list[bytes]:
        out = self._gcs.poll(now)
        return [out] if out else []

    def _until(self, done, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while True:
            with self._lock:
                if done(self._gcs):
                    return
                texts = [t[4] for t in self._gcs.statustexts[-10:]]
            assert time.monotonic() < end, f"no {what} within {timeout_s} s; heard {texts}"
            time.sleep(0.1)

    def _do(self, action) -> None:
        with self._lock:
            action(self._gcs, time.monotonic())

    def fly(self, items: list, timeout_s: float) -> None:
        self._until(lambda g: g.vehicle_mode is not None, 20, "heartbeat")
        self._do(lambda g, now: g.upload_mission(items, now))
        self._until(lambda g: g.upload_state != "in_progress", 30, "mission upload")
        self._do(lambda g, now: g.set_mode(CopterMode.GUIDED, now))
        self._until(lambda g: g.vehicle_mode == CopterMode.GUIDED, 20, "GUIDED")
        end = time.monotonic() + 60
        while not self._gcs.vehicle_armed:
            assert time.monotonic() < end, "the vehicle would not arm"
            self._do(lambda g, now: g.arm(now))
            time.sleep(1.0)
        self._until(lambda g: any("avoidd: mission finished" in t[4] for t in g.statustexts),
                    timeout_s, "'avoidd: mission finished'")

    def close(self) -> None:
        self._peer.close()


class Output:
    """A child's output lines, read by a thread, to wait on."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def text(self) -> str:
        self._reader.join(5)
        return "\n".join(self.lines)

    def wait_for(self, text: str, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(text in line for line in self.lines):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        tail = "\n".join(self.lines[-30:])
        raise AssertionError(f"no {text!r} within {timeout_s} s; output:\n{tail}")


def test_the_sdist_carries_what_the_readme_install_needs(tmp_path):
    code = ("import sys\nfrom setuptools import build_meta\n"
            "print(build_meta.build_sdist(sys.argv[1]))\n")
    built = _run([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT)
    assert built.returncode == 0, built.stderr[-2000:]
    name = built.stdout.strip().splitlines()[-1]
    with tarfile.open(tmp_path / name) as sdist:
        members = {m.split("/", 1)[1] for m in sdist.getnames() if "/" in m}
    for needed in ("setup.py", "config.yaml", "systemd/avoidd.service",
                   "systemd/avoidd.sysusers.conf", "systemd/mavlink-router/main.conf",
                   "worlds/dense_field.yaml", "missions/dense_field.waypoints",
                   "constraints/cp311.txt",
                   "constraints/cp310.txt"):
        assert needed in members, needed
