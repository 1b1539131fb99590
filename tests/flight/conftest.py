"""In-memory flights: the simulated vehicle, the daemon core and a ground station on one
simulated clock, with no sockets. Minutes of flight run in seconds."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from avoidd.companion import Companion
from avoidd.config import default_config
from avoidd.demo import planned_points
from avoidd.mavlink.copter import CopterMode
from avoidd.mission.items import MissionItem
from avoidd.mission.wpl import read_wpl
from avoidd.sim.gcs import GroundStation
from avoidd.sim.harness import Harness, Pipe
from avoidd.sim.options import SimOptions
from avoidd.sim.vehicle import SimVehicle

DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"


@dataclass
class Flight:
    harness: Harness
    sim: SimVehicle
    companion: Companion
    gcs: GroundStation
    channel: int  # the companion's link on the vehicle
    items: list[MissionItem]

    def texts(self, prefix: str = "avoidd: ") -> list[str]:
        return [t[4] for t in self.gcs.statustexts if t[4].startswith(prefix)]

    def upload(self, items: list[MissionItem]) -> None:
        self.items = items
        self.gcs.upload_mission(items, self.harness.now)
        assert self.harness.run_until(lambda: self.gcs.upload_state != "in_progress", 20)
        assert self.gcs.upload_state == "accepted", self.gcs.upload_error

    def start(self) -> None:
        """The pilot: GUIDED, then arm (retried until the EKF allows it)."""
        h = self.harness
        self.gcs.set_mode(CopterMode.GUIDED, h.now)
        assert h.run_until(lambda: self.gcs.vehicle_mode == CopterMode.GUIDED, 5)
        for _ in range(30):
            self.gcs.arm(h.now)
            if h.run_until(lambda: self.gcs.vehicle_armed, 1.0):
                return
        raise AssertionError("vehicle never armed")

    def fly_to_end(self, timeout_s: float = 300) -> None:
        assert self.harness.run_until(lambda: not self.sim.truth.armed, timeout_s), \
            f"mission did not end; avoidd said: {self.texts()}"
        self.harness.run_for(0.5)  # let the 10 Hz track record the disarmed vehicle

    def misses(self) -> list[float]:
        """Closest approach of the true track to each planned waypoint, in mission order."""
        points = planned_points(self.items, self.sim.options.home)
        track = self.sim.track
        out, start = [], 0
        for p in points[1:-1]:
            dists = [math.dist((s.north_m, s.east_m, s.down_m), p) for s in track[start:]]
            best = min(range(len(dists)), key=dists.__getitem__)
            out.append(dists[best])
            start += best
        return out


def make_flight(*, up: Pipe | None = None, down: Pipe | None = None, config=None,
                options: SimOptions | None = None) -> Flight:
    sim = SimVehicle(options or SimOptions(ekf_ready_s=2.0))
    harness = Harness(sim, step_s=0.01)
    companion = Companion(config or default_config(), harness.now)
    gcs = GroundStation(now=harness.now)
    channel = harness.attach(companion, up=up, down=down)
    harness.attach(gcs)
    assert harness.run_until(lambda: companion.link_up and gcs.vehicle_mode is not None, 5)
    return Flight(harness, sim, companion, gcs, channel, [])


def with_mission(config, **changes):
    return dataclasses.replace(config, mission=dataclasses.replace(config.mission, **changes))


@pytest.fixture
def demo_items() -> list[MissionItem]:
    return read_wpl(DEMO)
