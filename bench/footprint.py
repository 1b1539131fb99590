"""The whole daemon's footprint while it flies: the demo mission (dense_field) with the real
processes, as a drone runs them, sampled from /proc.

`avoidd sim` (the vehicle and a 30 Hz D435 rendering the world, in a process of its own),
`avoidd run` (the daemon, with its perception and planner processes) and MAVProxy as the
ground station over loopback UDP; MAVProxy uploads the mission, selects GUIDED and arms, as
a pilot does. Every `--sample-s` the daemon's process tree (the daemon and every process it
started) is read from /proc: CPU as a fraction of one core (the sum over its processes, from
utime + stime) and RSS (the sum of VmRSS). The simulator and MAVProxy are not counted.
`--cpus LIST` pins every process, simulator included, to those CPUs (`taskset -c`), e.g.
`--cpus 0` for a board with one core to spare.

Run: .venv/bin/python bench/footprint.py [--cpus LIST] [--timeout-s 150] [--camera-fps 30]
Needs MAVProxy (the `test` extra). The last line is one JSON object: `finished`,
`min_clearance_m` (airframe against the true world), `mission_s`, `cpu_cores_p50`,
`cpu_cores_peak`, `rss_mb_p50`, `rss_mb_peak`, `processes` (the most seen at once),
`samples`, `cpus`.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avoidd.config import default_config  # noqa: E402
from avoidd.resources import data_path  # noqa: E402
from avoidd.settings_from_config import airframe_half_m  # noqa: E402
from avoidd.sim.assessment import clearance  # noqa: E402
from avoidd.sim.ports import free_port  # noqa: E402
from avoidd.sim.processes import Process  # noqa: E402
from avoidd.sim.track import read_track  # noqa: E402
from avoidd.sim.world import load_world  # noqa: E402

BIN = Path(sys.executable).parent
WORLD = data_path("worlds", "dense_field.yaml")
MISSION = data_path("missions", "dense_field.waypoints")
_TICK_HZ = os.sysconf("SC_CLK_TCK")
_PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024


def process_tree(root: int) -> list[int]:
    """`root` and every process below it, from /proc's children lists."""
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        try:
            for task in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{task}/children") as f:
                    todo.extend(int(c) for c in f.read().split())
        except OSError:
            continue  # gone meanwhile
    return out


def cpu_and_rss(pids: list[int]) -> tuple[dict[int, float], float]:
    """Per process its CPU seconds so far, and the RSS of them all in MB."""
    cpu, rss_kb = {}, 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{pid}/statm") as f:
                resident = int(f.read().split()[1])
        except (OSError, IndexError, ValueError):
            continue
        cpu[pid] = (int(fields[11]) + int(fields[12])) / _TICK_HZ  # utime, stime
        rss_kb += resident * _PAGE_KB
    return cpu, rss_kb / 1024.0


class Sampler:
    """CPU cores and RSS of a process tree between successive samples."""

    def __init__(self, root: int) -> None:
        self.root = root
        self.cores: list[float] = []
        self.rss_mb: list[float] = []
        self.processes = 0
        self._last: tuple[float, dict[int, float]] | None = None

    def sample(self) -> None:
        now = time.monotonic()
        pids = process_tree(self.root)
        cpu, rss = cpu_and_rss(pids)
        self.processes = max(self.processes, len(cpu))
        if self._last is not None:
            then, before = self._last
            spent = sum(c - before.get(pid, 0.0) for pid, c in cpu.items())
            self.cores.append(max(spent, 0.0) / (now - then))
            self.rss_mb.append(rss)
        self._last = (now, cpu)


def _pinned(argv: list[str], cpus: str | None) -> list[str]:
    return ["taskset", "-c", cpus, *argv] if cpus else argv


def fly(tmp: Path, cpus: str | None, timeout_s: float, camera_fps: float,
        sample_s: float) -> dict:
    mavproxy = shutil.which("mavproxy.py", path=str(BIN)) or shutil.which("mavproxy.py")
    if mavproxy is None:
        raise SystemExit("footprint: needs MAVProxy (pip install 'avoidd[test]')")
    daemon_port, gcs_port, status_port = free_port(), free_port(), free_port()
    socket_path = tmp / "camera.sock"
    track_path = tmp / "track.jsonl"
    config = tmp / "config.yaml"
    config.write_text(f"link:\n  url: udpin:127.0.0.1:{daemon_port}\n"
                      f"camera:\n  source: sim\n  sim_socket: {socket_path}\n"
                      f"  fps: {int(camera_fps)}\n"
                      "recording:\n  flight_logs: false\n")
    procs: list[Process] = []
    try:
        procs.append(Process("avoidd sim", _pinned(
            [str(BIN / "avoidd"), "sim", "--tcp-port", "0", "--udp-out",
             f"127.0.0.1:{daemon_port}", "--udp-out", f"127.0.0.1:{gcs_port}",
             "--ekf-ready-s", "2", "--track", str(track_path), "--world", str(WORLD),
             "--camera-socket", str(socket_path), "--camera-fps", f"{camera_fps:g}"], cpus),
            cwd=ROOT))
        daemon = Process("avoidd run", _pinned(
            [str(BIN / "avoidd"), "run", "--config", str(config)], cpus), cwd=ROOT)
        procs.append(daemon)
        gcs = Process("mavproxy", _pinned(
            [mavproxy, f"--master=udpin:127.0.0.1:{gcs_port}",
             f"--out=udpout:127.0.0.1:{status_port}", "--no-state", "--nowait"], cpus),
            stdin=True, cwd=tmp)
        procs.append(gcs)
        gcs.wait_for("online system 1", 60)
        gcs.send(f"wp load {MISSION}")
        gcs.wait_for("Sent all", 60)
        sampler = Sampler(daemon.proc.pid)
        armed_at = _arm(gcs, track_path)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            sampler.sample()
            track = _track(track_path)
            if track and track[-1].landed and not track[-1].armed:
                break
            time.sleep(sample_s)
        track = _track(track_path)
    finally:
        for p in reversed(procs):
            p.stop()
    flown = [s for s in track if s.t_s >= armed_at]
    finished = bool(flown) and flown[-1].landed and not flown[-1].armed
    seen = clearance(track, load_world(WORLD), airframe_half_m(default_config()))
    airborne = [s.t_s for s in flown if not s.landed]
    return {
        "finished": finished, "min_clearance_m": round(seen.min_m, 3),
        "collided": seen.collided,
        "mission_s": round(airborne[-1] - airborne[0], 1) if airborne else None,
        "cpu_cores_p50": round(statistics.median(sampler.cores), 3) if sampler.cores else None,
        "cpu_cores_peak": round(max(sampler.cores), 3) if sampler.cores else None,
        "rss_mb_p50": round(statistics.median(sampler.rss_mb), 1) if sampler.rss_mb else None,
        "rss_mb_peak": round(max(sampler.rss_mb), 1) if sampler.rss_mb else None,
        "processes": sampler.processes, "samples": len(sampler.cores), "cpus": cpus or "all",
        "camera_fps": camera_fps}


def _track(path: Path) -> list:
    return list(read_track(path)) if path.exists() else []


def _arm(gcs: Process, track_path: Path) -> float:
    """GUIDED, then arm until the track says armed; the simulated time it armed at."""
    gcs.send("mode guided")
    end = time.monotonic() + 60
    while True:
        track = _track(track_path)
        if track and track[-1].armed:
            return track[-1].t_s
        if time.monotonic() > end:
            raise SystemExit("footprint: the vehicle never armed")
        gcs.send("arm throttle")
        time.sleep(1.0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpus", default=None, help="pin every process to these CPUs (taskset)")
    ap.add_argument("--timeout-s", type=float, default=150.0)
    ap.add_argument("--camera-fps", type=float, default=30.0)
    ap.add_argument("--sample-s", type=float, default=0.5)
    args = ap.parse_args(argv)
    if args.cpus is not None and shutil.which("taskset") is None:
        ap.error("--cpus needs taskset (util-linux)")
    if not 1 <= args.camera_fps <= 90:
        ap.error(f"--camera-fps must be 1..90, got {args.camera_fps:g}")
    with tempfile.TemporaryDirectory() as tmp:
        result = fly(Path(tmp), args.cpus, args.timeout_s, args.camera_fps, args.sample_s)
    print(f"footprint: {'finished' if result['finished'] else 'UNFINISHED'}, closest "
          f"{result['min_clearance_m']:.2f} m; daemon CPU {result['cpu_cores_p50']} cores "
          f"median, {result['cpu_cores_peak']} peak; RSS {result['rss_mb_p50']} MB median, "
          f"{result['rss_mb_peak']} MB peak, over {result['processes']} processes")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
