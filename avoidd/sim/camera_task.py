"""The built-in simulator's depth camera: frames at `fps` of sim time from the TRUE pose.

Frames are due at k / fps on the simulated clock, so `--time-scale 4` gives four times as
many per wall second. At each frame the vehicle's physics is caught up to the clock, the true
pose is read (position and yaw from `SimVehicle.truth`, roll and pitch from the airframe's
thrust direction, as ATTITUDE reports them) and the frame is stamped with that state's time
since boot: the clock of MAVLink time_boot_ms, which the daemon maps with TIMESYNC. When
rendering falls behind, frame times are skipped (counted), never queued.

Also here: the `avoidd sim` options that switch the camera on, parsed into a CameraSetup.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from avoidd.geometry import Pose, camera_mount
from avoidd.sim.camera_server import (
    CameraServer,
    FramePublisher,
    ProcessRenderer,
    PublisherStats,
    ThreadRenderer,
)
from avoidd.sim.depth_camera import CameraModel, CameraModelError
from avoidd.sim.vehicle import SimVehicle
from avoidd.sim.world import World, load_world
from avoidd.sim.world_file import WorldError

log = logging.getLogger(__name__)
POLL_S = 0.002  # wall seconds between looks at the clock while waiting for the next frame
DEFAULT_MOUNT = "0.10,0,-0.10,0,0,0"  # 10 cm ahead of and above the reference point, level


def true_body_pose(vehicle: SimVehicle) -> tuple[float, Pose]:
    """(seconds since boot, body FRD -> world NED) of the vehicle's true state right now.

    Read-only: roll and pitch come from the airframe's thrust direction, exactly what the
    simulator's ATTITUDE messages report.
    """
    truth = vehicle.truth
    roll, pitch = vehicle.autopilot.airframe.attitude()
    pose = Pose.from_euler((truth.north_m, truth.east_m, truth.down_m), roll, pitch,
                           truth.yaw_rad)
    return truth.t_s - vehicle.autopilot.boot_s, pose


@dataclass(frozen=True)
class CameraSetup:
    world: World
    model: CameraModel
    mount: Pose  # camera -> body
    socket_path: str


class CameraRun:
    """A running camera: its socket is bound; `close()` stops it and removes the socket."""

    def __init__(self, server: CameraServer, publisher: FramePublisher,
                 task: asyncio.Task) -> None:
        self.server = server
        self.publisher = publisher
        self.task = task
        task.add_done_callback(_report_failure)

    @property
    def stats(self) -> PublisherStats:
        return self.publisher.stats

    async def close(self) -> None:
        """Stop; a failure of the frame task was logged when it happened, not raised here."""
        self.task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await self.task
        await self.server.close()
        await self.publisher.renderer.close()


def _report_failure(task: asyncio.Task) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("camera: stopped publishing frames: %r", task.exception(),
                  exc_info=task.exception())


async def start_camera(setup: CameraSetup, vehicle: SimVehicle, clock: Callable[[], float],
                       stop: asyncio.Event | None = None, *,
                       in_process: bool = False) -> CameraRun:
    """Bind the socket and start the renderer now (so a bad path fails at start-up, and the
    renderer's start-up cost is paid before the first frame), then run the frames in a task.

    Rendering happens in a child process unless `in_process` (a thread of this one, which
    stalls the event loop during each cast: for tests).
    """
    renderer = (ThreadRenderer if in_process else ProcessRenderer)(setup.world, setup.model)
    server = CameraServer(setup.socket_path)
    await server.start()
    try:
        await renderer.start()
    except BaseException:
        await server.close()
        await renderer.close()
        raise
    publisher = FramePublisher(server, renderer)
    task = asyncio.create_task(_frames(vehicle, publisher, setup.mount, clock, stop),
                               name="sim camera")
    return CameraRun(server, publisher, task)


async def run_camera(vehicle: SimVehicle, world: World, model: CameraModel, mount: Pose,
                     socket_path: str, clock: Callable[[], float],
                     stop: asyncio.Event | None = None, *,
                     in_process: bool = False) -> PublisherStats:
    """Serve frames of `world` from `vehicle` on `socket_path` until `stop` (or cancelled)."""
    run = await start_camera(CameraSetup(world, model, mount, socket_path), vehicle, clock,
                             stop, in_process=in_process)
    try:
        await run.task
    finally:
        await run.close()
    return run.stats


async def _frames(vehicle: SimVehicle, publisher: FramePublisher, mount: Pose,
                  clock: Callable[[], float], stop: asyncio.Event | None) -> None:
    period = 1.0 / publisher.model.fps
    stop = stop or asyncio.Event()
    next_k = math.ceil(clock() / period - 1e-9)
    while not stop.is_set():
        now = clock()
        if now + 1e-9 < next_k * period:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(stop.wait(), POLL_S)
            continue
        due_k = math.floor(now / period + 1e-9)
        publisher.stats.skipped += due_k - next_k
        next_k = due_k + 1
        if not publisher.has_clients:
            continue  # nobody to see it: save the CPU
        vehicle.update(now)  # the physics up to now, as an incoming message would do
        t_s, body = true_body_pose(vehicle)
        await publisher.publish(round(t_s * 1e6), body.compose(mount))


# --- `avoidd sim` options -------------------------------------------------------------------
class CameraArgError(ValueError):
    """A bad camera option; the message starts with the option's name."""


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("simulated depth camera")
    g.add_argument("--world", default=None, metavar="FILE",
                   help="world file (YAML) the camera sees; enables the camera")
    g.add_argument("--camera-socket", default=None, metavar="PATH",
                   help="UNIX socket to publish depth frames on (needed with --world)")
    g.add_argument("--camera-resolution", default="640x480", metavar="WxH",
                   help="a D435 depth mode: 1280x720, 848x480, 640x480 (default), 640x360")
    g.add_argument("--camera-fps", default="30", metavar="FPS",
                   help="frames per second of the vehicle's clock, 1..90 (default 30, the "
                        "D435's; fewer leave more CPU to the daemon)")
    g.add_argument("--camera-noise", default=True, action=argparse.BooleanOptionalAction,
                   help="stereo noise, dropouts and flying pixels (default on)")
    g.add_argument("--camera-mount", default=DEFAULT_MOUNT, metavar="X,Y,Z,ROLL,PITCH,YAW",
                   help="camera position in body FRD (m) and its turn from looking ahead "
                        f"(deg; yaw right, pitch up); default {DEFAULT_MOUNT}")


def parse_camera_args(args: argparse.Namespace) -> CameraSetup | None:
    """The camera the options ask for, or None without --world; raise CameraArgError."""
    if args.world is None:
        if args.camera_socket is not None:
            raise CameraArgError("--camera-socket: needs --world (what would it see?)")
        return None
    if not args.camera_socket:
        raise CameraArgError("--camera-socket: required with --world")
    try:
        world = load_world(args.world)
    except WorldError as err:
        raise CameraArgError(f"--world: {err}") from err
    width, height = _resolution(args.camera_resolution)
    try:
        model = CameraModel.d435(width, height)
    except CameraModelError as err:
        raise CameraArgError(f"--camera-resolution: {str(err).split(': ', 1)[1]}") from err
    model = dataclasses.replace(model, fps=_fps(args.camera_fps))
    if not args.camera_noise:
        model = model.without_noise()
    return CameraSetup(world, model, _mount(args.camera_mount), str(args.camera_socket))


def _resolution(value: str) -> tuple[int, int]:
    w, sep, h = str(value).lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise CameraArgError(f"--camera-resolution: expected WxH, e.g. 640x480, got {value!r}")
    return int(w), int(h)


def _fps(value: str) -> float:
    try:
        fps = float(value)
    except ValueError:
        fps = math.nan
    if not 1.0 <= fps <= 90.0:
        raise CameraArgError(f"--camera-fps: expected a number in 1..90, got {value!r}")
    return fps


def _mount(value: str) -> Pose:
    parts = str(value).split(",")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) != 6 or not all(math.isfinite(n) for n in numbers):
        raise CameraArgError(f"--camera-mount: expected six numbers X,Y,Z,ROLL,PITCH,YAW, "
                             f"got {value!r}")
    x, y, z, roll, pitch, yaw = numbers
    return camera_mount((x, y, z), roll, pitch, yaw)
