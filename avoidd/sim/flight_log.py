"""What planning did in a simulated flight, kept for its report (avoidd.sim.scenario's
judge, the fault bench): the daemon reports these events to an observer
(avoidd.mission.ports.FlightObserver) and keeps no record of its own."""

from __future__ import annotations

from dataclasses import dataclass, field

from avoidd.geometry import NED
from avoidd.planning.replanner import PlanFailed


@dataclass
class FlightLog:
    """Paths flown (when, points, why), replans and failures counted, and latencies: from
    the map that showed a block to the brake, and to the first setpoint of the new path."""

    paths: list[tuple[float, tuple[NED, ...], str]] = field(default_factory=list)
    replans: int = 0
    failures: int = 0
    latencies_s: list[float] = field(default_factory=list)
    brake_latencies_s: list[float] = field(default_factory=list)
    brakes_s: list[float] = field(default_factory=list)  # when each brake came
    health: list[tuple[float, str, tuple[str, ...]]] = field(default_factory=list)

    def on_path(self, now: float, points: tuple[NED, ...], reason: str,
                replan: bool) -> None:
        if replan:
            self.replans += 1
        self.paths.append((now, points, reason))

    def on_replan_flown(self, latency_s: float) -> None:
        self.latencies_s.append(latency_s)

    def on_brake(self, now: float, latency_s: float) -> None:
        self.brake_latencies_s.append(latency_s)
        self.brakes_s.append(now)

    def on_failure(self, now: float, failed: PlanFailed) -> None:
        self.failures += 1

    def on_health(self, now: float, action: str, reasons: tuple[str, ...]) -> None:
        self.health.append((now, action, reasons))
