"""The asyncio transport over real sockets on 127.0.0.1: TCP clients, UDP out-links, clock."""

from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

import pytest

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.options import SimOptions
from avoidd.sim.ports import free_port
from avoidd.sim.server import serve

pytestmark = pytest.mark.realtime


class _UdpPeer(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.codec = Codec(1, 191)
        self.messages: list = []
        self.sim_addr = None

    def datagram_received(self, data: bytes, addr) -> None:
        self.sim_addr = addr
        self.messages.extend(self.codec.decode(data))


async def _read_until(reader: asyncio.StreamReader, codec: Codec, kind: str,
                      timeout_s: float = 3.0, match=lambda m: True):
    async def loop():
        while True:
            for msg in codec.decode(await reader.read(4096)):
                if msg.get_type() == kind and match(msg):
                    return msg
    return await asyncio.wait_for(loop(), timeout_s)


async def _scenario(tmp_path: Path) -> dict:
    tcp_port = free_port(socket.SOCK_STREAM)
    udp_port = free_port(socket.SOCK_DGRAM)
    loop = asyncio.get_running_loop()
    peer = _UdpPeer()
    udp, _ = await loop.create_datagram_endpoint(lambda: peer,
                                                 local_addr=("127.0.0.1", udp_port))
    ready, stop = asyncio.Event(), asyncio.Event()
    track = tmp_path / "track.jsonl"
    server = asyncio.create_task(serve(
        SimOptions(ekf_ready_s=0.5), tcp_port=tcp_port, udp_out=[("127.0.0.1", udp_port)],
        time_scale=10.0, track_path=track, ready=ready, stop=stop))
    await asyncio.wait_for(ready.wait(), 5.0)
    result: dict = {"ready_wall_s": loop.time()}
    gcs = Codec(255, 190)
    reader, writer = await asyncio.open_connection("127.0.0.1", tcp_port)
    hb = await _read_until(reader, gcs, "HEARTBEAT")
    result["hb_src"] = (hb.get_srcSystem(), hb.get_srcComponent())
    writer.write(gcs.encode(gcs.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, CopterMode.GUIDED, 0, 0, 0, 0, 0)))
    ack = await _read_until(reader, gcs, "COMMAND_ACK")
    result["mode_ack"] = ack.result
    # The UDP peer (a companion listening with udpin) talks back; its text reaches TCP.
    await asyncio.sleep(0.3)
    assert peer.sim_addr is not None
    udp.sendto(peer.codec.encode(peer.codec.mav.statustext_encode(4, b"from udp")),
               peer.sim_addr)
    text = await _read_until(reader, gcs, "STATUSTEXT", match=lambda m: m.text == "from udp")
    result["text_src"] = (text.get_srcSystem(), text.get_srcComponent())
    udp.sendto(peer.codec.encode(peer.codec.mav.timesync_encode(0, 77)), peer.sim_addr)
    await asyncio.sleep(0.3)
    replies = [m for m in peer.messages if m.get_type() == "TIMESYNC" and m.ts1 == 77]
    result["udp_timesync_tc1_s"] = replies[0].tc1 / 1e9 if replies else None
    att = [m for m in peer.messages if m.get_type() == "ATTITUDE"]
    result["udp_attitude_boot_s"] = att[-1].time_boot_ms / 1000.0
    result["wall_s"] = loop.time()
    writer.close()
    stop.set()
    await asyncio.wait_for(server, 5.0)
    udp.close()
    result["track"] = [json.loads(line) for line in track.read_text().splitlines()]
    return result


def test_serve_over_tcp_and_udp(tmp_path: Path) -> None:
    r = asyncio.run(_scenario(tmp_path))
    assert r["hb_src"] == (1, 1)
    assert r["mode_ack"] == mavlink.MAV_RESULT_ACCEPTED
    assert r["text_src"] == (1, 191)  # forwarded from the UDP link to the TCP link
    assert r["udp_timesync_tc1_s"] is not None
    # time_scale 10: the sim clock runs ten times the wall clock (streams lag up to 0.1 s)
    expected = 10.0 * (r["wall_s"] - r["ready_wall_s"])
    assert expected - 1.5 < r["udp_attitude_boot_s"] <= expected + 0.5
    track = r["track"]
    assert len(track) > 30
    times = [s["t_s"] for s in track]
    assert all(abs(b - a - 0.1) < 1e-6 for a, b in zip(times, times[1:]))  # 10 Hz sim time
    assert track[-1]["mode"] == CopterMode.GUIDED and track[0]["landed"] is True


def test_serve_with_no_links_returns_on_stop() -> None:
    async def run() -> None:
        ready, stop = asyncio.Event(), asyncio.Event()
        task = asyncio.create_task(serve(SimOptions(), tcp_port=None, ready=ready, stop=stop))
        await asyncio.wait_for(ready.wait(), 2.0)
        stop.set()
        await asyncio.wait_for(task, 2.0)

    asyncio.run(run())
