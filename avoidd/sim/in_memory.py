"""Fly a mission in memory: the simulated vehicle, the daemon core and a ground station
stepped on one simulated clock, with no sockets. Minutes of flight run in seconds,
deterministically; tests and benchmarks both use it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from avoidd.companion import Companion
from avoidd.config import Config, default_config
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.leg_flight import NO_WAY_FOUND
from avoidd.planning.compute import make_meter
from avoidd.sensing.recording import Recorder
from avoidd.settings_from_config import make_replanner
from avoidd.sim.flight_log import FlightLog
from avoidd.sim.gcs import GroundStation
from avoidd.sim.harness import Harness, Peer, Pipe
from avoidd.sim.onboard import OnboardPerception
from avoidd.sim.options import SimOptions
from avoidd.sim.planning_pump import SimulatedPlanning
from avoidd.sim.report import FlightSummary, summarize
from avoidd.sim.route import mission_route
from avoidd.sim.vehicle import SimVehicle
from avoidd.sim.world import World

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
    world: World | None = None
    onboard: OnboardPerception | None = None
    log: FlightLog = field(default_factory=FlightLog)  # what planning did, for reports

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

    def fly_to_end(self, timeout_s: float = 300, pilot_after_s: float | None = None) -> None:
        """Until the vehicle disarms. With `pilot_after_s`, a mission the daemon gave up
        ('no way found to item N: holding', the pilot's to decide) ends that long after, as
        unfinished, instead of hovering out the timeout."""
        seen = [0]
        held: list[float] = []

        def over() -> bool:
            if not self.sim.truth.armed:
                return True
            if pilot_after_s is None:
                return False
            statustexts = self.gcs.statustexts
            if not held and any(NO_WAY_FOUND in t[4] for t in statustexts[seen[0]:]):
                held.append(self.harness.now)
            seen[0] = len(statustexts)
            return bool(held) and self.harness.now >= held[0] + pilot_after_s

        if not self.harness.run_until(over, timeout_s) or held:
            raise FlightError(f"the mission did not end; avoidd said: {self.texts()}")
        self.harness.run_for(0.5)  # let the 10 Hz track record the disarmed vehicle

    def summary(self) -> FlightSummary:
        return summarize(self.sim.track, mission_route(self.items, self.sim.options.home))

    def misses(self) -> list[float]:
        """Closest approach of the true track to each waypoint (home and touchdown excluded)."""
        return self.summary().waypoint_miss_m[1:-1]


def blind_config(config: Config | None = None) -> Config:
    """`config` with the straight-line planner: with no world there is nothing to see, and
    a planner that needs a map would rightly hold forever."""
    config = config or default_config()
    return replace(config, planning=replace(config.planning, planner="straight_line"))


def make_flight(*, up: Pipe | None = None, down: Pipe | None = None,
                config: Config | None = None, options: SimOptions | None = None,
                world: World | None = None, camera_fps: float = 15.0,
                compute: str = "model",
                keep: Callable[[str, float], None] | None = None,
                recorder: Recorder | None = None) -> Flight:
    """A vehicle on the ground with the daemon core and a ground station linked to it.

    With a `world`, the simulated camera and the real perception and planning run on board
    (`avoidd.sim.onboard`), on the simulated clock; without one the flight is blind and the
    straight-line planner flies the mission (tests of the MAVLink side). Planning costs
    simulated time: `compute="model"` prices its work, so a flight is the same on every run;
    "wall" takes the wall time it took (avoidd.planning.compute). `keep`: where the
    companion keeps values a GCS sets (avoidd.params_file), as the daemon does. With a
    `recorder`, the daemon's MAVLink both ways and every depth frame it read are recorded,
    as `avoidd record` does, so `avoidd replay` rebuilds the flight's map."""
    sim = SimVehicle(options or SimOptions(ekf_ready_s=2.0))
    harness = Harness(sim, step_s=0.01)
    onboard = None
    log = FlightLog()
    if world is None:
        companion = Companion(blind_config(config), harness.now, observer=log, keep=keep)
    else:
        config = config or default_config()
        seed = sim.options.seed
        meter = make_meter(compute, seed=seed + 1)
        planning = SimulatedPlanning(make_replanner(config, meter), simulate_compute=True)
        onboard = OnboardPerception(config, world, sim, planning, camera_fps, seed)
        companion = Companion(config, harness.now, onboard.poses, planning, observer=log,
                              keep=keep, rebuild_planner=lambda cfg: planning.rebuild(
                                  make_replanner(cfg, meter)))
        wire_perception(harness, onboard, companion)
    gcs = GroundStation(now=harness.now, signing_key=sim.options.signing_key)
    peer: Peer = companion
    if recorder is not None:
        peer = _RecordedPeer(companion, recorder)
        if onboard is not None:
            onboard.record = recorder.add_frame
    channel = harness.attach(peer, up=up, down=down)
    harness.attach(gcs)
    if not harness.run_until(lambda: companion.link_up and gcs.vehicle_mode is not None, 5):
        raise FlightError("the daemon never heard the vehicle")
    return Flight(harness, sim, companion, gcs, channel, world=world, onboard=onboard,
                  log=log)


class _RecordedPeer:
    """The companion as the harness sees it, every byte it receives and sends recorded."""

    def __init__(self, peer: Peer, recorder: Recorder) -> None:
        self.peer = peer
        self.recorder = recorder

    def receive(self, data: bytes, now: float) -> None:
        self.recorder.add_mavlink(data, now)
        self.peer.receive(data, now)

    def poll(self, now: float) -> bytes:
        data = self.peer.poll(now)
        if data:
            self.recorder.add_mavlink(data, now, sent=True)
        return data


def wire_perception(harness: Harness, onboard: OnboardPerception,
                    companion: Companion) -> None:
    """Run `onboard` on every step, and hand the companion what the daemon hands it from
    the perception process: the camera's health, the newest map's time and the backstop's
    sectors, every step (the daemon reads them at each tick of its setpoint loop)."""
    harness.add_ticker(onboard.tick)
    harness.add_ticker(lambda now: _report_perception(onboard, companion))


def _report_perception(onboard: OnboardPerception, companion: Companion) -> None:
    companion.on_perception(onboard.frame_t_s, onboard.frozen_since_s, onboard.map_t_s)
    companion.on_clearance(onboard.clearance_m)
    sectors = onboard.poll_sectors()
    if sectors is not None:
        companion.on_obstacle_sectors(sectors)


def fly_mission(items: list[MissionItem], *, config: Config | None = None,
                options: SimOptions | None = None, timeout_s: float = 600,
                world: World | None = None) -> Flight:
    """Upload `items`, start as a pilot would, and fly until the vehicle disarms."""
    flight = make_flight(config=config, options=options, world=world)
    flight.upload(items)
    flight.start()
    flight.fly_to_end(timeout_s)
    return flight
