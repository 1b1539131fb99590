"""The shipped worlds' missions flown against ArduPilot Copter SITL (the real firmware, built
from source; how: the project's SITL notes), judged against the true world as the scenario
suite judges its own flights.

Run: .venv/bin/python bench/sitl.py --arducopter PATH [--defaults FILES] [--quick]
  [--worlds NAMES] [--no-takeover] [--no-kill] [--out DIR]
     .venv/bin/python bench/sitl.py --autopilot sim [--quick] ...
PATH defaults to $ARDUCOPTER; FILES (comma-separated SITL defaults files) to
Tools/autotest/default_params/copter.parm of the tree the binary was built in.
`--autopilot sim` flies the same rig with `avoidd sim` (no camera of its own) in SITL's
place, so a flight can be compared on both: every client on its one TCP port, GUID_TIMEOUT
given on its command line (it has no parameter protocol to set it through), the truth from
its SIM_STATE as from SITL's; it arms after its --ekf-ready-s (5 s).

Per flight it starts SITL at the world's home (SERIAL0: the ground station, SERIAL1: the
daemon, SERIAL2: the external camera, all TCP), `avoidd sim camera` rendering the world from
the pose SITL reports, `avoidd run`, and MAVProxy as the pilot's ground station, driven over
its stdin: GUID_TIMEOUT 0.5, the mission uploaded, GUIDED, armed (SITL's EKF takes about
40 s to accept GPS). MAVProxy forwards SITL's messages to a tap here, which asks for SIM_STATE
(SITL's true state, bench/sitl_truth.py) and keeps avoidd's STATUSTEXTs.

Flights: every world's mission to the end; dense_field again with the pilot selecting
LOITER on the way (RC3 held at mid, as a pilot's stick would be), then GUIDED, to the end;
and a mission whose daemon is killed with SIGKILL once it flies at --kill-speed. --quick:
dense_field and the takeover. Per flight it prints finished, collision and clearance against
the true world, flown path over the optimum and mission time, the time LOITER took to stop
the vehicle, and after the kill how far the vehicle went from the kill point (against the
README's bound at that speed) and how many of the daemon's children outlived it by a second.
The last line is one JSON object (bench/sitl_judge.py's summary).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidd.config import default_config  # noqa: E402
from avoidd.geo import GeoPoint  # noqa: E402
from avoidd.mavlink.codec import Codec  # noqa: E402
from avoidd.mavlink.copter import CopterMode  # noqa: E402
from avoidd.mission.wpl import write_wpl  # noqa: E402
from avoidd.sim.options import SimOptions  # noqa: E402
from avoidd.sim.processes import Process, UdpPeer  # noqa: E402
from avoidd.sim.scenario import (  # noqa: E402
    CAMERA_FPS,
    WORLDS,
    Scenario,
    judge_track,
    scenario_config,
    scenario_source,
)
from avoidd.sim.world import World  # noqa: E402
from bench.faults import stopping_m  # noqa: E402
from bench.sitl_judge import (  # noqa: E402
    SitlRun,
    estimate_error_m,
    overshoot,
    row,
    speed_m_s,
    stop_time_s,
    summary,
)
from bench.sitl_truth import SitlTruth  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MAVPROXY = (shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
            or shutil.which("mavproxy.py"))
GUID_TIMEOUT_S = 0.5
ARM_WITHIN_S = 120.0  # SITL's EKF accepts GPS after about 40 s
TAKEOVER_WORLD = "dense_field"
LOITER_HOLD_S = 6.0  # watched in LOITER before GUIDED is selected again
AFTER_KILL_S = 10.0
# A 40 m leg north over an empty world: kill -9 flights at cruise (3 and 4 m/s) away from
# anything (`--kill-world bench/worlds/open_leg.yaml`).
OPEN_LEG = ROOT / "bench" / "worlds" / "open_leg.yaml"


class FlightFailed(RuntimeError):
    """A step of a flight did not happen in time; one line saying which."""


def sitl_ports(instance: int) -> tuple[int, int, int]:
    """TCP ports of SERIAL0, SERIAL1 and SERIAL2 of SITL instance `instance` (-I)."""
    base = 5760 + 10 * instance
    return base, base + 2, base + 3


def sim_argv(port: int, home: GeoPoint) -> list[str]:
    """`avoidd sim` as the autopilot on `port`: the world's home, GUID_TIMEOUT, no camera of
    its own (the external camera renders from the pose it reports, as on SITL)."""
    return [sys.executable, "-m", "avoidd", "sim", "--tcp-port", str(port),
            "--home", f"{home.lat_deg},{home.lon_deg},{home.alt_m}",
            "--guid-timeout-s", f"{GUID_TIMEOUT_S:g}"]


def autopilot_ports(autopilot: str, instance: int) -> tuple[int, int, int]:
    """The ground station's, the daemon's and the camera's TCP ports: SITL's three serial
    ports, or `avoidd sim`'s one port, which serves many clients."""
    ports = sitl_ports(instance)
    return ports if autopilot == "sitl" else (ports[0],) * 3


def default_defaults(arducopter: Path) -> Path:
    """copter.parm of the source tree a build/sitl/bin/arducopter binary was built in."""
    return arducopter.resolve().parents[3] / "Tools" / "autotest" / "default_params" / \
        "copter.parm"


def sitl_argv(arducopter: Path, defaults: str, instance: int, home: GeoPoint) -> list[str]:
    return [str(arducopter), "--model", "+", "--speedup", "1", "--defaults", defaults,
            "-I", str(instance), "--home", f"{home.lat_deg},{home.lon_deg},{home.alt_m},0", "-w"]


def daemon_config(link_port: int, camera_socket: str, cruise_m_s: float | None = None,
                  map_budget_m: float | None = None) -> str:
    """The daemon's config.yaml: the shipped defaults on SITL's SERIAL1, seeing the camera
    in the scenario suite's mode (scenario_config: 640x360); `cruise_m_s` and `map_budget_m`
    override the guidance settings of those names."""
    cam = scenario_config("smooth").camera
    given = {"cruise_speed_m_s": cruise_m_s, "map_budget_m": map_budget_m}
    lines = [f"  {k}: {v:g}\n" for k, v in given.items() if v is not None]
    guidance = "guidance:\n" + "".join(lines) if lines else ""
    return (f"link:\n  url: tcp:127.0.0.1:{link_port}\n{guidance}"
            f"camera:\n  source: sim\n  sim_socket: {camera_socket}\n"
            f"  width: {cam.width}\n  height: {cam.height}\n  fx: {cam.fx}\n  fy: {cam.fy}\n"
            f"  cx: {cam.cx}\n  cy: {cam.cy}\n"
            "recording:\n  flight_logs: false\n")


def camera_argv(world_file: Path, master_port: int, camera_socket: str) -> list[str]:
    """`avoidd sim camera` as the scenario suite's camera: its resolution and frame rate."""
    cam = scenario_config("smooth").camera
    return [sys.executable, "-m", "avoidd", "sim", "camera", "--world", str(world_file),
            "--master", f"tcp:127.0.0.1:{master_port}", "--camera-socket", camera_socket,
            "--camera-resolution", f"{cam.width}x{cam.height}",
            "--camera-fps", f"{CAMERA_FPS:g}"]


def _tcp_ports_in_use() -> set[int]:
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as f:
            for line in f.readlines()[1:]:
                ports.add(int(line.split()[1].rsplit(":", 1)[1], 16))
    return ports


def _listening(port: int) -> bool:
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and int(fields[1].rsplit(":", 1)[1], 16) == port:
                    return True
    return False


def free_instance() -> int:
    used = _tcp_ports_in_use()
    for instance in range(1, 50):
        if not used.intersection(sitl_ports(instance)):
            return instance
    raise FlightFailed("no free SITL instance (its TCP ports are all taken)")


class TruthTap:
    """What MAVProxy forwards to its --out port, fed to a SitlTruth; its requests go back
    the same way (MAVProxy passes them on to SITL)."""

    def __init__(self, truth: SitlTruth) -> None:
        self.truth = truth
        self._codec = Codec(255, 191)
        self._peer = UdpPeer(self._receive, self._poll, timeout_s=0.1)
        self.port, self.lock = self._peer.port, self._peer.lock

    def _receive(self, data: bytes, now: float) -> None:
        for msg in self._codec.decode(data):
            self.truth.observe(msg, now)

    def _poll(self, now: float) -> list[bytes]:
        return [self._codec.encode(m) for m in self.truth.due_requests(now, self._codec.mav)]

    def close(self) -> None:
        self._peer.close(1.0)


@dataclass
class Rig:
    """The processes of one SITL flight and the tap that watches it."""

    truth: SitlTruth
    tap: TruthTap
    gcs: Process
    daemon: Process
    procs: list[Process]

    def wait(self, done: Callable[[SitlTruth], bool], timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.tap.lock:
                if done(self.truth):
                    return
            for p in self.procs:
                if p.proc.poll() is not None and p is not self.daemon:
                    raise FlightFailed(f"{p.name} exited ({p.proc.returncode}) waiting for "
                                       f"{what}: {' | '.join(p.lines[-5:])}")
            time.sleep(0.05)
        raise FlightFailed(f"no {what} within {timeout_s:.0f} s")


def _last(t: SitlTruth):
    return t.track[-1] if t.track else None


def _airborne_at(min_speed: float, min_height: float = 1.0) -> Callable[[SitlTruth], bool]:
    def done(t: SitlTruth) -> bool:
        s = _last(t)
        return s is not None and s.armed and -s.down_m > min_height and speed_m_s(s) >= min_speed
    return done


def _landed_disarmed(t: SitlTruth) -> bool:
    s = _last(t)
    return s is not None and not s.armed and s.landed


@contextlib.contextmanager
def rig(args: argparse.Namespace, world_file: Path, home: GeoPoint,
        work: Path) -> Iterator[Rig]:
    """The autopilot (SITL or `avoidd sim`), the camera, the daemon and MAVProxy for one
    flight; all stopped on leaving."""
    instance = free_instance()
    gcs_port, daemon_port, camera_port = autopilot_ports(args.autopilot, instance)
    sock_dir = tempfile.mkdtemp(prefix="avoidd-sitl-")  # short: a socket path is <108 bytes
    sock = os.path.join(sock_dir, "camera.sock")
    config = work / "config.yaml"
    config.write_text(daemon_config(daemon_port, sock, args.cruise_m_s, args.map_budget_m))
    env = {"PYTHONPATH": str(ROOT), "MAVLINK20": "1"}
    truth = SitlTruth(home)
    tap = TruthTap(truth)
    procs: list[Process] = []
    try:
        if args.autopilot == "sitl":
            argv = sitl_argv(args.arducopter, args.defaults, instance, home)
        else:
            argv = sim_argv(gcs_port, home)
        procs.append(Process(args.autopilot, argv, cwd=work, env=env,
                             log=work / f"{args.autopilot}.log"))
        end = time.monotonic() + 30
        while not _listening(gcs_port):
            if time.monotonic() > end or procs[0].proc.poll() is not None:
                raise FlightFailed(f"{args.autopilot} never listened on {gcs_port}: "
                                   + " | ".join(procs[0].lines[-5:]))
            time.sleep(0.1)
        gcs = Process("mavproxy", [MAVPROXY, f"--master=tcp:127.0.0.1:{gcs_port}",
                                   f"--out=udpout:127.0.0.1:{tap.port}", "--no-state",
                                   "--nowait", "--streamrate=-1"], stdin=True, cwd=work, env=env,
                      log=work / "mavproxy.log")
        procs.append(gcs)
        procs.append(Process("camera", camera_argv(world_file, camera_port, sock), cwd=work,
                             env=env, log=work / "camera.log"))
        daemon = Process("avoidd run", [sys.executable, "-m", "avoidd", "run", "--config",
                                        str(config)], cwd=work, env=env,
                         log=work / "daemon.log")
        procs.append(daemon)
        yield Rig(truth, tap, gcs, daemon, procs)
    finally:
        for p in reversed(procs):
            p.stop()
        tap.close()
        shutil.rmtree(sock_dir, ignore_errors=True)


def start_mission(r: Rig, mission: Path, set_guid_timeout: bool = True) -> None:
    """As a pilot at MAVProxy does: GUID_TIMEOUT set (unless the autopilot was started
    with it), the mission uploaded (and avoidd saying it loaded it), GUIDED, then arm until
    the autopilot says armed."""
    r.gcs.wait_for("online system 1", 60)
    if set_guid_timeout:
        r.gcs.wait_for("Received", 120)  # MAVProxy sets only a parameter it has downloaded
        _set_parameter(r.gcs, "GUID_TIMEOUT", GUID_TIMEOUT_S)
    r.gcs.send(f"wp load {mission}")
    r.gcs.wait_for("Sent all", 60)
    r.wait(lambda t: t.said("avoidd: mission loaded"), 60, "'avoidd: mission loaded'")
    r.gcs.send("mode guided")
    r.wait(lambda t: t.mode == CopterMode.GUIDED and bool(t.track), 30, "GUIDED and the truth")
    end = time.monotonic() + ARM_WITHIN_S
    while not r.truth.armed:
        if time.monotonic() > end:
            raise FlightFailed(f"never armed within {ARM_WITHIN_S:.0f} s")
        r.gcs.send("arm throttle")
        with contextlib.suppress(FlightFailed):
            r.wait(lambda t: t.armed, 3.0, "armed")


def _set_parameter(gcs: Process, name: str, value: float, attempts: int = 3) -> None:
    """`param set`, then `param show` until MAVProxy shows the value."""
    for _ in range(attempts):
        gcs.send(f"param set {name} {value}")
        time.sleep(1.0)
        mark = len(gcs.lines)
        gcs.send(f"param show {name}")
        line = gcs.lines[gcs.wait_for(name, 10, start=mark)]  # after the prompt, if any
        with contextlib.suppress(IndexError, ValueError):
            if abs(float(line.split(name, 1)[1].split()[0]) - value) < 1e-6:
                return
    raise FlightFailed(f"{name} never became {value}")


def _to_the_end(r: Rig, timeout_s: float) -> bool:
    r.wait(lambda t: t.said("avoidd: mission finished"), timeout_s, "'mission finished'")
    r.wait(_landed_disarmed, 60, "landed and disarmed")
    return True


def _take_over(r: Rig) -> float | None:
    """LOITER on the way (RC3 at mid first), GUIDED again after LOITER_HOLD_S; the time
    LOITER took to bring the vehicle to rest."""
    r.wait(_airborne_at(1.0), 90, "cruise at 1 m/s")
    r.gcs.send("rc 3 1500")
    time.sleep(0.5)
    r.gcs.send("mode loiter")
    selected = r.truth.boot_s(time.monotonic())
    r.wait(lambda t: t.mode == CopterMode.LOITER, 5, "LOITER")
    time.sleep(LOITER_HOLD_S)
    with r.tap.lock:
        stop = stop_time_s(list(r.truth.track), selected)
    r.gcs.send("mode guided")
    r.wait(lambda t: t.said("avoidd: mission resumed"), 15, "'mission resumed'")
    return stop


def _children(pid: int) -> list[int]:
    """Every descendant of `pid`, from /proc."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            with contextlib.suppress(OSError):
                kids = [int(k) for k in (task / "children").read_text().split()]
                out += kids
                todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _kill(r: Rig, speed: float) -> tuple[float, int]:
    """SIGKILL the daemon once the vehicle flies at `speed`; (the kill on SITL's clock,
    children alive a second later, who are then killed too)."""
    r.wait(_airborne_at(speed), 120, f"cruise at {speed} m/s")
    children = _children(r.daemon.proc.pid)
    r.daemon.proc.kill()
    killed = r.truth.boot_s(time.monotonic())
    time.sleep(1.0)
    left = [c for c in children if _alive(c)]
    for c in left:
        with contextlib.suppress(OSError):
            os.kill(c, signal.SIGKILL)
    time.sleep(AFTER_KILL_S - 1.0)
    return killed, len(left)


def fly(world: str, kind: str, args: argparse.Namespace) -> SitlRun:
    """One flight of `world`'s mission on SITL: kind mission, takeover or kill9."""
    spec, items = scenario_source(Scenario(world, 0))
    world_file = ROOT / "worlds" / f"{world}.yaml" if world in WORLDS else Path(world).resolve()
    work = args.out / f"{Scenario(world, 0).label}_{kind}"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    mission = work / "mission.waypoints"
    write_wpl(mission, items)
    config = default_config()
    result = SitlRun(world=Scenario(world, 0).label, kind=kind, finished=False, verdict=None)
    track: list = []
    killed = None
    try:
        with rig(args, world_file, spec.home, work) as r:
            try:
                start_mission(r, mission, set_guid_timeout=args.autopilot == "sitl")
                if kind == "takeover":
                    result.takeover_stop_s = _take_over(r)
                if kind == "kill9":
                    killed, result.orphans = _kill(r, args.kill_speed)
                else:
                    result.finished = _to_the_end(r, args.timeout_s)
            finally:
                with r.tap.lock:
                    track = list(r.truth.track)
                    estimates = list(r.truth.estimates)
                    texts = [f"{r.truth.boot_s(t.at_s):8.2f} {t.text}\n" for t in r.truth.texts]
                result.ekf_error_m = estimate_error_m(estimates)
                (work / "estimates.jsonl").write_text("".join(
                    json.dumps(e) + "\n" for e in estimates))
                (work / "texts.log").write_text("".join(texts))
    except (FlightFailed, AssertionError) as err:  # AssertionError: Process.wait_for's
        result.error = str(err).splitlines()[0]
    (work / "track.jsonl").write_text("".join(json.dumps(asdict(s)) + "\n" for s in track))
    if any(sample.armed for sample in track):
        result.verdict = judge_track(track, World(spec), items, spec.home, config)
    if killed is not None:
        result.kill = overshoot(track, killed)
        if result.kill is not None:
            options = SimOptions(guid_timeout_s=GUID_TIMEOUT_S)
            result.kill_bound_m = stopping_m(result.kill.speed_m_s, config, options)
    return result


def flights(args: argparse.Namespace) -> list[tuple[str, str]]:
    """(world, kind) in the order flown."""
    if args.quick:
        return [("dense_field", "mission"), (TAKEOVER_WORLD, "takeover")]
    out = [(w, "mission") for w in args.worlds]
    if args.takeover:
        out.append((TAKEOVER_WORLD, "takeover"))
    if args.kill:
        out.append((args.kill_world, "kill9"))
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The options, checked; exits with a one-line error as argparse does."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--autopilot", choices=("sitl", "sim"), default="sitl",
                        help="ArduPilot SITL (default) or avoidd's own simulator")
    parser.add_argument("--arducopter", type=Path, default=os.environ.get("ARDUCOPTER"),
                        help="the SITL binary (default: $ARDUCOPTER)")
    parser.add_argument("--defaults", default=None,
                        help="SITL defaults file(s), comma-separated (default: copter.parm "
                             "beside the binary's source tree)")
    parser.add_argument("--quick", action="store_true",
                        help="dense_field and the pilot takeover only")
    parser.add_argument("--worlds", default=",".join(WORLDS),
                        help="comma-separated shipped names or world files (default: all five)")
    parser.add_argument("--takeover", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--kill", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--kill-world", default="single_obstacle")
    parser.add_argument("--kill-speed", type=float, default=1.5,
                        help="m/s the vehicle flies at when the daemon is killed")
    parser.add_argument("--cruise-m-s", type=float, default=None,
                        help="the daemon's cruise speed (default: config.yaml's, 3 m/s)")
    parser.add_argument("--map-budget-m", type=float, default=None,
                        help="the daemon's guidance.map_budget_m (0: no speed cap on slow "
                             "maps; for kill -9 flights at cruise on a loaded machine)")
    parser.add_argument("--timeout-s", type=float, default=240.0,
                        help="seconds from arming for the daemon to finish the mission")
    parser.add_argument("--out", type=Path, default=None,
                        help="logs per flight (default: out/sitl, out/sitl-sim)")
    args = parser.parse_args(argv)
    args.out = args.out or Path("out/sitl" if args.autopilot == "sitl" else "out/sitl-sim")
    if args.autopilot == "sitl":
        check_arducopter(parser, args, "or set $ARDUCOPTER")
    args.worlds = [w for w in args.worlds.split(",") if w]
    return args


def check_arducopter(parser: argparse.ArgumentParser, args: argparse.Namespace,
                     hint: str) -> None:
    """`args.arducopter` as an executable Path and `args.defaults` filled in from the tree it
    was built in, or the parser's error (`hint`: the other ways to give it)."""
    if args.arducopter is None:
        parser.error(f"--arducopter: required ({hint})")
    args.arducopter = Path(args.arducopter)
    if not os.access(args.arducopter, os.X_OK):
        parser.error(f"--arducopter: {args.arducopter} is not an executable")
    args.defaults = args.defaults or str(default_defaults(args.arducopter))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if MAVPROXY is None:
        sys.exit("bench/sitl.py: MAVProxy (mavproxy.py) is not installed")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # so every child is stopped too
    runs = []
    started = time.monotonic()
    for world, kind in flights(args):
        run = fly(world, kind, args)
        runs.append(run)
        print(row(run), flush=True)
    print(f"\n{len(runs)} flights in {time.monotonic() - started:.0f} s; logs in {args.out}")
    print(json.dumps(summary(runs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
