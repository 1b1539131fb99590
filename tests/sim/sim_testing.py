"""A tiny in-memory GCS/companion for the simulator tests, on a simulated clock.

Deliberately separate from avoidd.sim.gcs (the product's ground station): these tests check
the vehicle against the MAVLink protocol itself, with nothing of ours in between.
"""

from __future__ import annotations

from collections.abc import Callable

from avoidd.mavlink.codec import Codec, MAVLinkMessage, mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.options import SimOptions
from avoidd.sim.vehicle import SimVehicle

STEP_S = 0.01
POSITION_ONLY = 3576  # MAVLink: POSITION_TARGET_TYPEMASK, x/y/z used
VELOCITY_ONLY = 3527
POS_VEL = 3520
POS_VEL_ACC = 3072


class Link:
    """One peer on its own channel; every message it receives is kept with its arrival time."""

    def __init__(self, world: World, system: int, component: int) -> None:
        self.world = world
        self.codec = Codec(system, component)
        self.channel = world.vehicle.open_channel()
        self.inbox: list[tuple[float, MAVLinkMessage]] = []

    @property
    def mav(self) -> mavlink.MAVLink:
        return self.codec.mav

    def send(self, msg: MAVLinkMessage) -> None:
        self.world.vehicle.receive(self.channel, self.codec.encode(msg), self.world.now)

    def send_raw(self, data: bytes) -> None:
        self.world.vehicle.receive(self.channel, data, self.world.now)

    def pump(self) -> None:
        for msg in self.codec.decode(self.world.vehicle.drain(self.channel)):
            self.inbox.append((self.world.now, msg))

    def received(self, kind: str, since: float = -1.0) -> list[MAVLinkMessage]:
        return [m for t, m in self.inbox if m.get_type() == kind and t >= since]

    def times(self, kind: str, since: float = -1.0) -> list[float]:
        return [t for t, m in self.inbox if m.get_type() == kind and t >= since]

    def texts(self) -> list[str]:
        return [m.text for m in self.received("STATUSTEXT")]

    def wait_for(self, kind: str, timeout_s: float = 2.0,
                 match: Callable[[MAVLinkMessage], bool] = lambda m: True) -> MAVLinkMessage:
        start = len(self.inbox)
        found: list[MAVLinkMessage] = []

        def done() -> bool:
            found[:] = [m for _, m in self.inbox[start:] if m.get_type() == kind and match(m)]
            return bool(found)

        assert self.world.run_until(done, timeout_s), f"no {kind} within {timeout_s} s"
        return found[0]

    # --- commands --------------------------------------------------------------------------
    def command(self, command: int, *params: float, target_component: int = 1) -> int:
        """COMMAND_LONG to the vehicle; returns the COMMAND_ACK result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.pump()  # so the answer is told apart from earlier ones
        start = len(self.inbox)
        self.send(self.mav.command_long_encode(1, target_component, command, 0, *p))
        self.pump()
        acks = [m for _, m in self.inbox[start:]
                if m.get_type() == "COMMAND_ACK" and m.command == command]
        assert acks, f"no COMMAND_ACK for {command}"
        return acks[0].result

    def set_mode(self, mode: CopterMode) -> int:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(mode))

    def arm(self) -> int:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def takeoff(self, alt_m: float) -> int:
        return self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m)

    def setpoint(self, type_mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0),
                 acc=(0.0, 0.0, 0.0), yaw: float = 0.0, yaw_rate: float = 0.0,
                 frame: int = mavlink.MAV_FRAME_LOCAL_NED) -> None:
        self.send(self.mav.set_position_target_local_ned_encode(
            0, 1, 1, frame, type_mask, *pos, *vel, *acc, yaw, yaw_rate))


class World:
    """The vehicle, its links and one simulated clock stepped in STEP_S increments."""

    def __init__(self, options: SimOptions | None = None, **overrides) -> None:
        if options is None:
            options = SimOptions(**overrides)
        self.vehicle = SimVehicle(options, now=0.0)
        self.links: list[Link] = []
        self._steps = 0

    @property
    def now(self) -> float:
        return self._steps * STEP_S

    def link(self, system: int = 255, component: int = 190) -> Link:
        link = Link(self, system, component)
        self.links.append(link)
        return link

    def step(self) -> None:
        self._steps += 1
        self.vehicle.update(self.now)
        for link in self.links:
            link.pump()

    def run(self, seconds: float) -> None:
        end = self._steps + round(seconds / STEP_S)
        while self._steps < end:
            self.step()

    def run_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        end = self._steps + round(timeout_s / STEP_S)
        while self._steps < end:
            if done():
                return True
            self.step()
        return done()

    # --- flight helpers ---------------------------------------------------------------------
    def flying_guided(self, gcs: Link, alt_m: float = 10.0) -> None:
        """Wait for the EKF, arm in GUIDED, take off to `alt_m` and settle there."""
        self.run_until(lambda: self.vehicle.autopilot.ekf_ready, 30.0)
        assert gcs.set_mode(CopterMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.takeoff(alt_m) == mavlink.MAV_RESULT_ACCEPTED
        assert self.run_until(lambda: abs(self.vehicle.truth.down_m + alt_m) < 0.05, 30.0)
        self.run(1.0)


# --- mission protocol, GCS side ------------------------------------------------------------
def upload(link: Link, items: list, legacy: bool = False, timeout_s: float = 5.0) -> int:
    """Upload MissionItems (item 0 = home) answering each MISSION_REQUEST; returns the ack."""
    from avoidd.mavlink.mission_items import GLOBAL_FRAMES

    start = len(link.inbox)
    link.send(link.mav.mission_count_encode(1, 1, len(items), 0))
    answered = start
    end = link.world.now + timeout_s
    while link.world.now < end:
        for _, msg in link.inbox[answered:]:
            kind = msg.get_type()
            if kind == "MISSION_ACK":
                return msg.type
            if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                item = items[msg.seq]
                if legacy:
                    x, y = item.x, item.y
                    if item.frame in GLOBAL_FRAMES:
                        x, y = item.x / 1e7, item.y / 1e7
                    link.send(link.mav.mission_item_encode(
                        1, 1, msg.seq, item.frame, item.command, item.current,
                        item.autocontinue, item.param1, item.param2, item.param3,
                        item.param4, x, y, item.z, 0))
                else:
                    link.send(item.to_msg(link.mav, 1, 1))
        answered = len(link.inbox)
        link.world.step()
    raise AssertionError("no MISSION_ACK")


def download(link: Link, legacy: bool = False) -> list:
    """Download the mission with MISSION_REQUEST_INT (or legacy MISSION_REQUEST)."""
    from avoidd.mavlink.mission_items import MissionItem

    link.send(link.mav.mission_request_list_encode(1, 1, 0))
    count = link.wait_for("MISSION_COUNT").count
    kind = "MISSION_ITEM" if legacy else "MISSION_ITEM_INT"
    items = []
    for seq in range(count):
        if legacy:
            link.send(link.mav.mission_request_encode(1, 1, seq, 0))
        else:
            link.send(link.mav.mission_request_int_encode(1, 1, seq, 0))
        items.append(MissionItem.from_msg(link.wait_for(kind, match=lambda m, s=seq: m.seq == s)))
    link.send(link.mav.mission_ack_encode(1, 1, mavlink.MAV_MISSION_ACCEPTED, 0))
    return items
