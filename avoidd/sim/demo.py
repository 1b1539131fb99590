"""`avoidd demo`: the simulator, the daemon and a ground station in one process over UDP.

The ground station uploads a sample mission with the mission protocol, selects GUIDED and
arms, exactly as a pilot with Mission Planner would; the daemon does the rest. Afterwards
the simulator's true track is summarised and drawn. All three run `--time-scale` times faster
than real time, each on its own clock as autopilot and companion do in a real vehicle.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from avoidd.app import Daemon
from avoidd.clock import Clock
from avoidd.compat import BaseExceptionGroup, TaskGroup
from avoidd.config import ConfigError, ViewConfig, default_config
from avoidd.errors import ViewError
from avoidd.mapping.snapshot import snapshot_occupied_centres
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.transport import Link, make_link
from avoidd.mission.wpl import WplError, read_wpl
from avoidd.perception.core import PerceptionReport
from avoidd.resources import data_path
from avoidd.settings_from_config import airframe_half_m, mount
from avoidd.sim.assessment import clearance
from avoidd.sim.camera_task import CameraSetup
from avoidd.sim.depth_camera import CameraModel
from avoidd.sim.gcs import GroundStation
from avoidd.sim.in_memory import blind_config
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.report import MapView, format_summary, summarize, write_flight_png
from avoidd.sim.route import mission_route
from avoidd.sim.server import serve
from avoidd.sim.track import read_track
from avoidd.sim.world import World, load_world
from avoidd.sim.world_file import WorldError
from avoidd.systemd_notify import Notifier

DEMO_MISSION = data_path("missions", "dense_field.waypoints")
DEMO_WORLD = data_path("worlds", "dense_field.yaml")
AIRBORNE_M = 1.0  # climbed above this: the vehicle flew, so a disarm after it is the end


@dataclass(frozen=True)
class DemoFlight:
    track_path: Path
    world: World | None
    perception: PerceptionReport | None  # the daemon's last map report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission", type=Path, default=DEMO_MISSION,
                        help="QGC WPL 110 file to fly (default: missions/dense_field.waypoints, "
                             "17 m north through the obstacle field)")
    parser.add_argument("--out", type=Path, default=Path("out/demo"),
                        help="folder for the track and the PNG")
    parser.add_argument("--world", default=str(DEMO_WORLD),
                        help="world the simulated depth camera sees (default: "
                             "worlds/dense_field.yaml, 20 obstacles the mission weaves "
                             "through); 'none': no camera, and the straight-line planner")
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="simulated seconds per wall second")
    parser.add_argument("--position-noise-m", type=float, default=0.02,
                        help="GPS-like noise on the reported position (std dev, m)")
    parser.add_argument("--wind-speed-m-s", type=float, default=2.0)
    parser.add_argument("--tcp-port", type=int, default=0,
                        help="also serve the simulator on this TCP port (e.g. 5760 for "
                             "Mission Planner to watch); 0: off")
    parser.add_argument("--timeout-s", type=float, default=600.0,
                        help="give up after this much simulated time")
    parser.add_argument("--view", action="store_true",
                        help="serve the live 3D view (needs the 'view' extra) for Foxglove or "
                             "Lichtblick to open at ws://127.0.0.1:PORT")
    parser.add_argument("--view-port", type=int, metavar="PORT",
                        help="the live view's port (0: any free one; default: view.port "
                             "of the shipped config)")
    parser.add_argument("--view-mcap", type=Path, metavar="FILE.mcap",
                        help="with --view, also record the view's stream to this MCAP file")



async def _pump(gcs: GroundStation, link: Link, clock: Clock) -> None:
    async def rx() -> None:
        while True:
            data = await link.recv()
            gcs.receive(data, clock.now())
            link.confirm()  # only the simulator sends here: answer it (transport pins it)
            link.send(gcs.poll(clock.now()))

    task = asyncio.create_task(rx())
    try:
        while True:
            link.send(gcs.poll(clock.now()))
            await clock.sleep(0.05)
    finally:
        task.cancel()


async def _wait(clock: Clock, done, timeout_s: float, what: str) -> None:
    end = clock.now() + timeout_s
    while not done():
        if clock.now() > end:
            raise TimeoutError(f"demo: timed out waiting for {what}")
        await clock.sleep(0.1)


class _Printer:
    """Echo the STATUSTEXTs the ground station receives, as a GCS message pane would."""

    def __init__(self, gcs: GroundStation, clock: Clock) -> None:
        self.gcs, self.clock, self.seen = gcs, clock, 0

    async def run(self) -> None:
        while True:
            for t, sysid, compid, _sev, text in self.gcs.statustexts[self.seen:]:
                print(f"  [{t:7.1f} s] {sysid}/{compid}: {text}")
            self.seen = len(self.gcs.statustexts)
            await self.clock.sleep(0.2)


async def fly(items: list[MissionItem], options: SimOptions, clock: Clock, out: Path,
              tcp_port: int | None, timeout_s: float, world: World | None,
              view: ViewConfig | None = None) -> DemoFlight:
    """Fly `items` in the simulator under the daemon, with the depth camera looking at
    `world` when there is one; `view`: the live view's settings (None: no view)."""
    out.mkdir(parents=True, exist_ok=True)
    track_path = out / "track.jsonl"
    track_path.unlink(missing_ok=True)
    daemon_port, gcs_port = free_port(), free_port()
    ready, stop = asyncio.Event(), asyncio.Event()
    config = default_config()
    camera = None
    cam_config = dataclasses.replace(config.camera, source="none")
    if world is not None:
        socket_path = str(out / "camera.sock")
        camera = CameraSetup(world, CameraModel(), mount(config.camera), socket_path)
        cam_config = dataclasses.replace(config.camera, source="sim", sim_socket=socket_path)
    # The demo's flight is not one of the vehicle's: no flight log of it in the service's folder.
    config = dataclasses.replace(
        config, link=dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{daemon_port}"),
        camera=cam_config, recording=dataclasses.replace(config.recording, flight_logs=False))
    if world is None:
        config = blind_config(config)
    if view is not None:
        config = dataclasses.replace(config, view=view)
    daemon = Daemon(config, clock=clock, notifier=Notifier(None))
    gcs_link = make_link(f"udpin:127.0.0.1:{gcs_port}")
    await gcs_link.open()
    gcs = GroundStation(now=clock.now())
    async with TaskGroup() as tg:
        sim_task = tg.create_task(serve(
            options, tcp_port=tcp_port, udp_out=[("127.0.0.1", daemon_port),
                                                 ("127.0.0.1", gcs_port)],
            time_scale=clock.scale, track_path=track_path, ready=ready, stop=stop,
            camera=camera))
        await ready.wait()
        daemon_task = tg.create_task(daemon.run())
        if view is not None:
            tg.create_task(_tell_view(daemon))
        pump = tg.create_task(_pump(gcs, gcs_link, clock))
        printer = tg.create_task(_Printer(gcs, clock).run())
        try:
            await _script(gcs, clock, items, timeout_s)
        finally:
            await clock.sleep(1.0)
            report = daemon.perception.latest if daemon.perception else None
            daemon.stop_requested.set()
            await daemon_task
            stop.set()
            await sim_task
            pump.cancel()
            printer.cancel()
    await gcs_link.close()
    return DemoFlight(track_path, world, report)


async def _tell_view(daemon: Daemon) -> None:
    """Say where the view is once the daemon serves it."""
    while daemon.view is None:
        await asyncio.sleep(0.05)
    print(f"live view: open {daemon.view.url} in Foxglove or Lichtblick")


async def _script(gcs: GroundStation, clock: Clock, items: list[MissionItem],
                  timeout_s: float) -> None:
    """What the pilot does: upload, GUIDED, arm; then watch until the vehicle has landed."""
    await _wait(clock, lambda: gcs.vehicle_mode is not None, 10, "the vehicle's heartbeat")
    gcs.upload_mission(items, clock.now())
    await _wait(clock, lambda: gcs.upload_state in ("accepted", "failed"), 30, "mission upload")
    if gcs.upload_state != "accepted":
        raise RuntimeError(f"demo: mission upload failed: {gcs.upload_error}")
    print(f"uploaded {len(items)} mission items")
    gcs.set_mode(CopterMode.GUIDED, clock.now())
    await _wait(clock, lambda: gcs.vehicle_mode == CopterMode.GUIDED, 10, "GUIDED")
    end = clock.now() + timeout_s
    while True:
        await _arm(gcs, clock)
        print("armed in GUIDED: avoidd takes over")
        climbed = False

        def landed_after_flight() -> bool:
            nonlocal climbed
            position = gcs.local_position
            climbed = climbed or (position is not None and -position[2] > AIRBORNE_M)
            return not gcs.vehicle_armed

        await _wait(clock, landed_after_flight, end - clock.now(), "the end of the mission")
        if climbed:
            return
        # The autopilot disarms a vehicle left on the ground (DISARM_DELAY), as when the
        # daemon waits for a camera late to start (a busy CPU): arm again, as a pilot would.
        print("disarmed on the ground before taking off (avoidd waiting for its camera?): "
              "arming again")


async def _arm(gcs: GroundStation, clock: Clock) -> None:
    end = clock.now() + 60
    while not gcs.vehicle_armed:  # arming is refused until the EKF has a position
        if clock.now() > end:
            raise TimeoutError("demo: the vehicle would not arm")
        gcs.arm(clock.now())
        await clock.sleep(1.0)


def main(args: argparse.Namespace) -> int:
    try:
        items = read_wpl(args.mission)
    except (OSError, WplError) as err:
        print(f"avoidd demo: {err}", file=sys.stderr)
        return 2
    if not (args.time_scale > 0 and math.isfinite(args.time_scale)):
        print("avoidd demo: --time-scale must be a positive number", file=sys.stderr)
        return 2
    options = SimOptions(position_noise_m=args.position_noise_m,
                         wind_speed_m_s=args.wind_speed_m_s, wind_from_deg=300.0,
                         gust_m_s=args.wind_speed_m_s / 2)
    world = None
    if args.world != "none":
        try:
            world = load_world(args.world)
        except (OSError, WorldError) as err:
            print(f"avoidd demo: {err}", file=sys.stderr)
            return 2
    view = None
    if args.view:
        try:
            view = dataclasses.replace(
                default_config().view, enabled=True,
                port=default_config().view.port if args.view_port is None else args.view_port,
                mcap_file=str(args.view_mcap) if args.view_mcap else "")
        except ConfigError as err:
            print(f"avoidd demo: --view: {err}", file=sys.stderr)
            return 2
    elif args.view_mcap:
        print("avoidd demo: --view-mcap needs --view", file=sys.stderr)
        return 2
    clock = Clock(args.time_scale, start_s=0.0)
    where = f" in {world.name}" if world else ""
    print(f"avoidd demo: flying {args.mission.name}{where} at {args.time_scale:g}x real time")
    try:
        flight = asyncio.run(fly(items, options, clock, args.out, args.tcp_port or None,
                                 args.timeout_s, world, view))
    except ConfigError as err:  # --view without the view extra
        print(f"avoidd demo: {err}", file=sys.stderr)
        return 2
    except BaseExceptionGroup as group:
        failures, rest = group.split((TimeoutError, RuntimeError, ViewError))
        if rest is not None or failures is None:
            raise
        for err in failures.exceptions:
            print(err, file=sys.stderr)
        return 1
    track = list(read_track(flight.track_path))
    points = mission_route(items, options.home)
    summary = summarize(track, points)
    png = args.out / "demo.png"
    write_flight_png(png, track, points, title=f"avoidd demo: {args.mission.name}",
                     map_view=_map_view(flight, track))
    print(format_summary(summary))
    if world is not None:
        config = default_config()
        seen = clearance(track, world, airframe_half_m(config))
        verdict = "COLLISION" if seen.collided else "no collision"
        print(f"closest approach of the airframe to an obstacle: {seen.min_m:.2f} m "
              f"({verdict}; the planner keeps {config.planning.margin_m:.2f} m of margin)")
    if flight.perception is not None:
        st = flight.perception.stats
        print(f"perception: {st['frames']} frames, {st['inserted']} mapped, "
              f"{st['dropped_no_pose']} without a pose, map "
              f"{flight.perception.map.num_leaves} leaves")
    print(f"track: {flight.track_path}\nplot:  {png}")
    return 0


def _map_view(flight: DemoFlight, track: list) -> MapView | None:
    """The last map, as voxels from 0.3 m above the ground up, against the true world."""
    if flight.perception is None or flight.world is None:
        return None
    occupied = snapshot_occupied_centres(flight.perception.snapshot)
    outlines = flight.world.outlines_at(track[-1].t_s if track else 0.0)
    return MapView(occupied, flight.perception.snapshot.resolution_m, outlines,
                   slice_down_m=(-100.0, -0.3))
