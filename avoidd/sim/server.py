"""Thin asyncio transport for SimVehicle: a TCP server like SITL's 5760 and UDP out-links.

All behaviour lives in the sans-I/O vehicle; this only pumps bytes and runs the one
simulated clock: sim time = time_scale * wall time since start, physics updated about
TICK_HZ times a wall second, output flushed after each update.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from avoidd.sim.camera_task import CameraSetup, start_camera
from avoidd.sim.options import SimOptions
from avoidd.sim.track import append_sample
from avoidd.sim.vehicle import SimVehicle

log = logging.getLogger(__name__)
TICK_HZ = 100.0
MAX_TCP_BACKLOG_BYTES = 1 << 20  # a client that stops reading loses output, not our memory


class _UdpLinks(asyncio.DatagramProtocol):
    """One UDP socket; each destination address is a channel, replies from it go there."""

    def __init__(self, vehicle: SimVehicle, channels: dict[tuple[str, int], int],
                 clock) -> None:
        self.vehicle = vehicle
        self.channels = channels
        self.clock = clock

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        channel = self.channels.get((addr[0], addr[1]))
        if channel is not None:
            self.vehicle.receive(channel, data, self.clock())

    def error_received(self, exc: Exception) -> None:
        log.debug("udp: %s", exc)  # e.g. the peer is not listening yet: keep sending


def _resolve_ipv4(host: str, port: int) -> tuple[str, int]:
    info = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    return info[0][4][0], info[0][4][1]


async def serve(options: SimOptions, *, tcp_port: int | None = 5760,
                tcp_host: str = "127.0.0.1", udp_out: Sequence[tuple[str, int]] = (),
                time_scale: float = 1.0, track_path: Path | None = None,
                ready: asyncio.Event | None = None, stop: asyncio.Event | None = None,
                camera: CameraSetup | None = None) -> None:
    """Run the simulated vehicle until `stop` is set (forever if None, until cancelled);
    with `camera`, its depth camera publishes frames rendered at the true pose."""
    if time_scale <= 0:
        raise ValueError(f"time_scale must be > 0, got {time_scale!r}")
    loop = asyncio.get_running_loop()
    start = loop.time()

    def clock() -> float:
        return (loop.time() - start) * time_scale

    vehicle = SimVehicle(options, now=0.0)
    writers: dict[int, asyncio.StreamWriter] = {}
    udp_channels: dict[tuple[str, int], int] = {}
    server: asyncio.base_events.Server | None = None
    transport: asyncio.DatagramTransport | None = None
    track_file: TextIO | None = None
    camera_run = None

    async def on_client(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        channel = vehicle.open_channel()
        writers[channel] = writer
        try:
            while data := await reader.read(4096):
                vehicle.receive(channel, data, clock())
        except ConnectionError:
            pass
        finally:
            writers.pop(channel, None)
            vehicle.close_channel(channel)
            writer.close()

    stop = stop or asyncio.Event()
    try:
        if camera is not None:
            camera_run = await start_camera(camera, vehicle, clock, stop)
        if tcp_port is not None:
            server = await asyncio.start_server(on_client, tcp_host, tcp_port)
        if udp_out:
            for host, port in udp_out:
                udp_channels[_resolve_ipv4(host, port)] = vehicle.open_channel()
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _UdpLinks(vehicle, udp_channels, clock), local_addr=("0.0.0.0", 0))
        if track_path is not None:
            track_file = track_path.open("a")
        if ready is not None:
            ready.set()
        while not stop.is_set():
            vehicle.update(clock())
            _flush(vehicle, writers, transport, udp_channels)
            if track_file is not None:
                for sample in vehicle.track:
                    append_sample(track_file, sample)
            vehicle.track.clear()  # the server's vehicle: written out, not kept in memory
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=1.0 / TICK_HZ)
    finally:
        if camera_run is not None:
            await camera_run.close()
        if server is not None:
            server.close()
        for writer in list(writers.values()):
            writer.close()
        if server is not None:
            with contextlib.suppress(Exception):
                await server.wait_closed()
        if transport is not None:
            transport.close()
        if track_file is not None:
            track_file.close()


def _flush(vehicle: SimVehicle, writers: dict[int, asyncio.StreamWriter],
           transport: asyncio.DatagramTransport | None,
           udp_channels: dict[tuple[str, int], int]) -> None:
    for channel, writer in list(writers.items()):
        data = vehicle.drain(channel)
        backlog = writer.transport.get_write_buffer_size()
        if data and not writer.is_closing() and backlog < MAX_TCP_BACKLOG_BYTES:
            writer.write(data)
    if transport is not None:
        for addr, channel in udp_channels.items():
            data = vehicle.drain(channel)
            if data:
                transport.sendto(data, addr)
