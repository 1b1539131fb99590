"""`avoidd sim`: run the simulated vehicle over TCP and UDP until SIGINT or SIGTERM; or, as
`avoidd sim gen-world` and `avoidd sim check-world`, make or check a world (`world_cli`); or,
as `avoidd sim camera`, the depth camera for an external autopilot (`camera_cli`).

Options arrive as strings and are checked here so a bad value gives one line naming the
option (exit 2), instead of a traceback or argparse's usage dump.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from avoidd.geo import GeoPoint
from avoidd.mavlink.signing import KeyFileError, read_key_file
from avoidd.sim.camera_cli import add_command as add_external_camera_command
from avoidd.sim.camera_cli import main as run_external_camera_command
from avoidd.sim.camera_task import (
    CameraArgError,
    CameraSetup,
    add_camera_arguments,
    parse_camera_args,
)
from avoidd.sim.options import SimOptions, SimOptionsError
from avoidd.sim.server import serve
from avoidd.sim.world_cli import add_commands as add_world_commands
from avoidd.sim.world_cli import run as run_world_command

_D = SimOptions()
OPTION_OF_FIELD = {
    "position_noise_m": "--position-noise-m", "wind_speed_m_s": "--wind-speed-m-s",
    "wind_from_deg": "--wind-from-deg", "gust_m_s": "--gust-m-s",
    "ekf_ready_s": "--ekf-ready-s", "home": "--home", "seed": "--seed",
    "guid_timeout_s": "--guid-timeout-s",
}


class ArgError(ValueError):
    """A bad command-line value; the message starts with the option's name."""


@dataclass(frozen=True)
class SimConfig:
    options: SimOptions
    tcp_port: int | None
    udp_out: list[tuple[str, int]]
    time_scale: float
    track: Path | None
    camera: CameraSetup | None = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    h = _D.home
    parser.add_argument("--tcp-port", default="5760", metavar="PORT",
                        help="TCP port for GCS/companion clients, 0 disables (default 5760)")
    parser.add_argument("--udp-out", action="append", default=[], metavar="HOST:PORT",
                        help="also send to this UDP address (peer listens with udpin); "
                             "repeatable")
    parser.add_argument("--time-scale", default="1.0", metavar="X",
                        help="simulated seconds per wall second (default 1.0)")
    parser.add_argument("--position-noise-m", default=str(_D.position_noise_m), metavar="M",
                        help="std dev of GPS noise on the reported position")
    parser.add_argument("--wind-speed-m-s", default=str(_D.wind_speed_m_s), metavar="M_S",
                        help="steady wind speed")
    parser.add_argument("--wind-from-deg", default=str(_D.wind_from_deg), metavar="DEG",
                        help="direction the wind blows from")
    parser.add_argument("--gust-m-s", default=str(_D.gust_m_s), metavar="M_S",
                        help="std dev of random gusts")
    parser.add_argument("--ekf-ready-s", default=str(_D.ekf_ready_s), metavar="S",
                        help="arming is refused before this sim time")
    parser.add_argument("--home", default=f"{h.lat_deg},{h.lon_deg},{h.alt_m}",
                        metavar="LAT,LON,ALT", help="home and EKF origin (deg, deg, m AMSL)")
    parser.add_argument("--guid-timeout-s", default=str(_D.guid_timeout_s), metavar="S",
                        help="GUID_TIMEOUT: a target's velocity feed-forward stops moving it "
                             "this long after the last setpoint (ArduPilot's default 3)")
    parser.add_argument("--seed", default=str(_D.seed), metavar="N",
                        help="seed of the GPS noise and gust random streams")
    parser.add_argument("--track", default=None, metavar="FILE",
                        help="append the true track as JSON lines to FILE")
    parser.add_argument("--signing-key-file", default=None, metavar="FILE",
                        help="MAVLink 2 signing key file, as the daemon's link."
                             "signing_key_file: sign everything, drop unsigned frames")
    parser.add_argument("--streams-on-request", action="store_true",
                        help="send only HEARTBEAT until a link asks for a message with "
                             "SET_MESSAGE_INTERVAL, as SITL does with its stream rates 0")
    add_camera_arguments(parser)
    add_external_camera_command(add_world_commands(parser))


def parse_config(args: argparse.Namespace) -> SimConfig:
    """Check every option; raise ArgError naming the first bad one."""
    tcp_port = _int(args.tcp_port, "--tcp-port")
    if not 0 <= tcp_port <= 65535:
        raise ArgError(f"--tcp-port: {tcp_port} is not a port number (0-65535)")
    udp_out = [_host_port(v) for v in args.udp_out or []]
    time_scale = _float(args.time_scale, "--time-scale")
    if time_scale <= 0:
        raise ArgError(f"--time-scale: must be > 0, got {args.time_scale}")
    track = None
    if args.track is not None:
        track = Path(args.track)
        if not track.parent.is_dir():
            raise ArgError(f"--track: directory {track.parent} does not exist")
    try:
        options = SimOptions(
            home=_home(args.home),
            ekf_ready_s=_float(args.ekf_ready_s, "--ekf-ready-s"),
            position_noise_m=_float(args.position_noise_m, "--position-noise-m"),
            wind_speed_m_s=_float(args.wind_speed_m_s, "--wind-speed-m-s"),
            wind_from_deg=_float(args.wind_from_deg, "--wind-from-deg"),
            gust_m_s=_float(args.gust_m_s, "--gust-m-s"),
            seed=_int(args.seed, "--seed"),
            guid_timeout_s=_float(args.guid_timeout_s, "--guid-timeout-s"),
            signing_key=_signing_key(getattr(args, "signing_key_file", None)),
            streams_on_request=bool(getattr(args, "streams_on_request", False)),
        )
    except SimOptionsError as err:
        option = OPTION_OF_FIELD.get(err.field, err.field)
        raise ArgError(f"{option}: {str(err).split(': ', 1)[1]}") from err
    try:
        camera = parse_camera_args(args)
    except CameraArgError as err:
        raise ArgError(str(err)) from err
    return SimConfig(options, tcp_port or None, udp_out, time_scale, track, camera)


def main(args: argparse.Namespace) -> int:
    if getattr(args, "sim_command", None) == "camera":
        return run_external_camera_command(args)
    if getattr(args, "sim_command", None):
        return run_world_command(args)
    try:
        config = parse_config(args)
    except ArgError as err:
        print(f"avoidd sim: error: {err}", file=sys.stderr)
        return 2
    try:
        asyncio.run(_run(config))
    except OSError as err:
        print(f"avoidd sim: error: {err}", file=sys.stderr)
        return 1
    return 0


async def _run(config: SimConfig) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    ready = asyncio.Event()
    task = asyncio.create_task(serve(
        config.options, tcp_port=config.tcp_port, udp_out=config.udp_out,
        time_scale=config.time_scale, track_path=config.track, ready=ready, stop=stop,
        camera=config.camera))
    ready_wait = asyncio.create_task(ready.wait())
    await asyncio.wait({task, ready_wait}, return_when=asyncio.FIRST_COMPLETED)
    if ready.is_set():
        where = [f"tcp 127.0.0.1:{config.tcp_port}"] if config.tcp_port else []
        where += [f"udp out {h}:{p}" for h, p in config.udp_out]
        print(f"avoidd sim: running ({', '.join(where) or 'no links'}), "
              f"time scale {config.time_scale:g}", file=sys.stderr, flush=True)
    ready_wait.cancel()
    await task


def _float(value: object, option: str) -> float:
    try:
        out = float(str(value))
    except ValueError:
        raise ArgError(f"{option}: expected a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ArgError(f"{option}: expected a finite number, got {value!r}")
    return out


def _int(value: object, option: str) -> int:
    try:
        return int(str(value))
    except ValueError:
        raise ArgError(f"{option}: expected an integer, got {value!r}") from None


def _signing_key(path: str | None) -> bytes | None:
    if path is None:
        return None
    try:
        return read_key_file(path)
    except KeyFileError as err:
        raise ArgError(f"--signing-key-file: {path}: {err}") from err


def _host_port(value: str) -> tuple[str, int]:
    host, sep, port = str(value).rpartition(":")
    if not sep or not host:
        raise ArgError(f"--udp-out: expected HOST:PORT, got {value!r}")
    number = _int(port, "--udp-out")
    if not 1 <= number <= 65535:
        raise ArgError(f"--udp-out: {number} is not a port number (1-65535)")
    return host, number


def _home(value: str) -> GeoPoint:
    parts = str(value).split(",")
    if len(parts) != 3:
        raise ArgError(f"--home: expected LAT,LON,ALT, got {value!r}")
    lat, lon, alt = (_float(p, "--home") for p in parts)
    return GeoPoint(lat, lon, alt)


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="avoidd sim")
    add_arguments(_parser)
    sys.exit(main(_parser.parse_args()))
