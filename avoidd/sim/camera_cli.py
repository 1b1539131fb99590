"""`avoidd sim camera`: the simulated depth camera for another simulator's vehicle (ArduPilot
SITL, say), rendering a world from the pose the autopilot on `--master` reports
(`avoidd.sim.external_camera`), until SIGINT or SIGTERM.

A bad world file, link URL or option gives one line naming it and exit 2; a link that cannot
be opened at all (an address not on this machine) exits 2 too, one that is merely not up yet
(SITL still starting) is retried by the link itself.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
from dataclasses import dataclass
from typing import Any

from avoidd.config import default_config
from avoidd.errors import LinkError
from avoidd.mavlink.link_url import parse_link_url
from avoidd.sim.camera_task import (
    CameraArgError,
    CameraSetup,
    add_camera_arguments,
    parse_camera_args,
)

DEFAULT_RATE_HZ = 50.0


@dataclass(frozen=True)
class ExternalCameraConfig:
    master: str
    camera: CameraSetup
    stream_rate_hz: float | None  # None: ask for nothing, take the rates the autopilot has


def add_command(sub: Any) -> None:
    """Add `camera` to `avoidd sim`'s subcommands (`sub`: its add_subparsers result)."""
    cam = sub.add_parser("camera", help="depth camera for an external autopilot (SITL): "
                                        "renders --world from the pose it reports")
    cam.add_argument("--master", required=True, metavar="URL",
                     help="the autopilot's link, as the daemon's link.url: tcp:HOST:PORT, "
                          "udpin:HOST:PORT, udpout:HOST:PORT, serial:/dev/X:BAUD")
    cam.add_argument("--stream-rate-hz", default=str(DEFAULT_RATE_HZ), metavar="HZ",
                     help="rate asked for LOCAL_POSITION_NED and ATTITUDE, 0 asks for none "
                          f"(default {DEFAULT_RATE_HZ:g})")
    add_camera_arguments(cam)


def parse_config(args: argparse.Namespace) -> ExternalCameraConfig:
    """Check every option; raise CameraArgError naming the first bad one."""
    try:
        parse_link_url(args.master)
    except ValueError as err:
        raise CameraArgError(f"--master: {err}") from None
    try:
        rate = float(args.stream_rate_hz)
    except ValueError:
        rate = math.nan
    if not (math.isfinite(rate) and rate >= 0):
        raise CameraArgError(f"--stream-rate-hz: expected a number >= 0, got "
                             f"{args.stream_rate_hz!r}")
    if args.world is None:
        raise CameraArgError("--world: required (the world the camera sees)")
    if args.camera_socket is None:
        args.camera_socket = default_config().camera.sim_socket
    camera = parse_camera_args(args)
    assert camera is not None  # --world is given
    return ExternalCameraConfig(args.master, camera, rate or None)


def main(args: argparse.Namespace) -> int:
    try:
        config = parse_config(args)
    except CameraArgError as err:
        return _fail(str(err), 2)
    try:
        asyncio.run(_run(config))
    except LinkError as err:
        return _fail(str(err), 2 if err.permanent else 1)
    except OSError as err:
        return _fail(str(err), 1)
    return 0


async def _run(config: ExternalCameraConfig) -> None:
    from avoidd.sim.external_camera import run_external_camera

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    c = config.camera
    print(f"avoidd sim camera: following {config.master}, frames on {c.socket_path}",
          file=sys.stderr, flush=True)
    await run_external_camera(config.master, c.world, c.model, c.mount, c.socket_path, stop,
                              stream_rate_hz=config.stream_rate_hz)


def _fail(message: str, code: int) -> int:
    print(f"avoidd sim camera: error: {message}", file=sys.stderr)
    return code
