"""Fly a mission in memory: the simulated vehicle, the daemon core and a ground station
stepped on one simulated clock, with no sockets. Minutes of flight run in seconds,
deterministically; tests and benchmarks both use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from avoidd.companion import Companion
from avoidd.config import Config, default_config
from avoidd.mavlink.copter import CopterMode
from avoidd.mission.items import MissionItem
from avoidd.sim.gcs import GroundStation
from avoidd.sim.harness import Harness, Pipe
from avoidd.sim.options import SimOptions
from avoidd.sim.report import FlightSummary, summarize
from avoidd.sim.route import mission_route
from avoidd.sim.vehicle import SimVehicle

PREFIX = "avoidd: "


class FlightError(AssertionError):
    """The in-memory flight did not get where it should have; the message says where."""


@dataclass
class Flight:
    harness: Harness
    sim: SimVehicle
    companion: Companion
    gcs: GroundStation
    channel: int  # the companion's link on the vehicle
    items: list[MissionItem] = field(default_factory=list)

    def texts(self) -> list[str]:
        """avoidd's STATUSTEXTs as the ground station received them."""
        return [t[4] for t in self.gcs.statustexts if t[4].startswith(PREFIX)]

    def upload(self, items: list[MissionItem]) -> None:
        self.items = items
        self.gcs.upload_mission(items, self.harness.now)
        self.harness.run_until(lambda: self.gcs.upload_state != "in_progress", 20)
        if self.gcs.upload_state != "accepted":
            raise FlightError(f"mission upload failed: {self.gcs.upload_error}")

    def start(self) -> None:
        """What the pilot does: select GUIDED, then arm (retried until the EKF allows it)."""
        h = self.harness
        self.gcs.set_mode(CopterMode.GUIDED, h.now)
        if not h.run_until(lambda: self.gcs.vehicle_mode == CopterMode.GUIDED, 5):
            raise FlightError("the vehicle did not enter GUIDED")
        for _ in range(30):
            self.gcs.arm(h.now)
            if h.run_until(lambda: self.gcs.vehicle_armed, 1.0):
                return
        raise FlightError("the vehicle never armed")

    def fly_to_end(self, timeout_s: float = 300) -> None:
        if not self.harness.run_until(lambda: not self.sim.truth.armed, timeout_s):
            raise FlightError(f"the mission did not end; avoidd said: {self.texts()}")
        self.harness.run_for(0.5)  # let the 10 Hz track record the disarmed vehicle

    def summary(self) -> FlightSummary:
        return summarize(self.sim.track, mission_route(self.items, self.sim.options.home))

    def misses(self) -> list[float]:
        """Closest approach of the true track to each waypoint (home and touchdown excluded)."""
        return self.summary().waypoint_miss_m[1:-1]


def make_flight(*, up: Pipe | None = None, down: Pipe | None = None,
                config: Config | None = None, options: SimOptions | None = None) -> Flight:
    """A vehicle on the ground with the daemon core and a ground station linked to it."""
    sim = SimVehicle(options or SimOptions(ekf_ready_s=2.0))
    harness = Harness(sim, step_s=0.01)
    companion = Companion(config or default_config(), harness.now)
    gcs = GroundStation(now=harness.now)
    channel = harness.attach(companion, up=up, down=down)
    harness.attach(gcs)
    if not harness.run_until(lambda: companion.link_up and gcs.vehicle_mode is not None, 5):
        raise FlightError("the daemon never heard the vehicle")
    return Flight(harness, sim, companion, gcs, channel)


def fly_mission(items: list[MissionItem], *, config: Config | None = None,
                options: SimOptions | None = None, timeout_s: float = 600) -> Flight:
    """Upload `items`, start as a pilot would, and fly until the vehicle disarms."""
    flight = make_flight(config=config, options=options)
    flight.upload(items)
    flight.start()
    flight.fly_to_end(timeout_s)
    return flight
