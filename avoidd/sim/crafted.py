"""Frames, mission items and loopback sockets crafted by hand, for probes and tests that play
the autopilot, the ground station or an attacker: one definition, so the hostile-input bench
and the tests send the same bytes."""

from __future__ import annotations

import asyncio
import socket

from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.sim.options import SimOptions

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP = mavlink.MAV_CMD_NAV_WAYPOINT


def heartbeat(codec: Codec, mode: int = CopterMode.GUIDED, armed: bool = True) -> bytes:
    """An ArduCopter HEARTBEAT from `codec`'s system and component."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return codec.encode(codec.mav.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, mode,
        mavlink.MAV_STATE_ACTIVE))


def item_at(seq: int, north: float, east: float, alt: float, command: int = WP) -> MissionItem:
    """A mission item `north`, `east` metres from the simulator's home, `alt` above it."""
    geo = ned_to_geo(SimOptions().home, north, east, 0.0)
    return MissionItem(seq, REL, command, x=round(geo.lat_deg * 1e7),
                       y=round(geo.lon_deg * 1e7), z=alt)


def home_item() -> MissionItem:
    """Item 0, the simulator's home, as Mission Planner uploads it."""
    home = SimOptions().home
    return MissionItem(0, mavlink.MAV_FRAME_GLOBAL, WP, x=round(home.lat_deg * 1e7),
                       y=round(home.lon_deg * 1e7), z=home.alt_m)


def takeoff_item(seq: int = 1, alt: float = 5.0) -> MissionItem:
    return MissionItem(seq, REL, mavlink.MAV_CMD_NAV_TAKEOFF, z=alt)


def loopback_socket() -> socket.socket:
    """A non-blocking UDP socket on an ephemeral loopback port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def drain(s: socket.socket) -> int:
    """How many datagrams were waiting at `s` (all read)."""
    n = 0
    while True:
        try:
            s.recv(65536)
        except BlockingIOError:
            return n
        n += 1


class LinkAttack:
    """An autopilot and an attacker at two loopback addresses, both talking to the daemon's
    port, counting what the daemon sends back to each."""

    def __init__(self, port: int) -> None:
        self.target = ("127.0.0.1", port)
        self.autopilot = loopback_socket()
        self.attacker = loopback_socket()
        self.at_autopilot = 0
        self.at_attacker = 0

    def hostile(self, datagrams: list[bytes]) -> None:
        for data in datagrams:
            self.attacker.sendto(data, self.target)

    async def rounds(self, autopilot: Codec, datagrams: list[bytes], n: int = 30,
                     period_s: float = 0.05, armed: bool = True) -> None:
        """`n` rounds of one autopilot HEARTBEAT and every hostile datagram."""
        for _ in range(n):
            self.autopilot.sendto(heartbeat(autopilot, armed=armed), self.target)
            self.hostile(datagrams)
            await asyncio.sleep(period_s)
            self.count()

    def count(self) -> None:
        self.at_attacker += drain(self.attacker)
        self.at_autopilot += drain(self.autopilot)

    def close(self) -> None:
        self.autopilot.close()
        self.attacker.close()
