"""How the sequencer talks to planning, wherever it runs: ask for a leg, report progress,
collect updates. PlannerProcess (avoidd.planning.process) is the port for planners with a
process of their own; `InlinePlanning` runs a planner that needs none (straight_line) in the
caller's process. The in-memory simulator's port, which also prices compute time and takes
the fault suite's faults, is avoidd.sim.planning_pump."""

from __future__ import annotations

from typing import Protocol

from avoidd.geometry import NED
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.replanner import Replanner, Update

MAX_CHAINED_STEPS = 4  # brake, replan, refine: a bound, should a step leave work forever


class PlanningPort(Protocol):
    def request(self, leg_id: int, start: NED, goal: NED, now: float) -> None: ...
    def cancel(self) -> None: ...
    def progress(self, reference: NED, vehicle: NED, velocity: NED, now: float) -> None: ...
    def poll(self, now: float) -> list[Update]: ...
    def ready(self, now: float) -> bool: ...


class InlinePlanning:
    """The Replanner stepped in the caller's process whenever it is polled: what a planner
    that needs no map and little compute gets. It is never silent (`alive`, and heard at
    every call), and a restart or a rebuild starts its leg anew."""

    def __init__(self, replanner: Replanner, now: float = 0.0) -> None:
        self.replanner = replanner
        self.restarts = 0
        self._heard_s: float | None = now

    @property
    def alive(self) -> bool:
        return True

    @property
    def last_heard_s(self) -> float | None:
        return self._heard_s

    def rebuild(self, replanner: Replanner) -> None:
        """Plan with `replanner` from now on (its settings were changed): a restart."""
        self.replanner.cancel()
        self.replanner = replanner
        self.restart()

    def restart(self) -> None:
        """What the old planner owed is dropped: the sequencer plans its leg anew."""
        self.restarts += 1
        self.replanner.cancel()
        self.replanner.world = None

    def submit_map(self, export: MapExport, now: float) -> None:
        self._heard_s = now
        self.replanner.on_map(export)

    def request(self, leg_id: int, start: NED, goal: NED, now: float) -> None:
        self._heard_s = now
        self.replanner.request(leg_id, start, goal)

    def cancel(self) -> None:
        self.replanner.cancel()

    def progress(self, reference: NED, vehicle: NED, velocity: NED, now: float) -> None:
        self.replanner.progress(reference, vehicle, velocity, now)

    def ready(self, now: float) -> bool:
        self._heard_s = now
        return self.replanner.has_work

    def poll(self, now: float) -> list[Update]:
        """Every update the work waiting gives, steps chained as the planner process chains
        them (the replan after a brake, a refinement)."""
        self._heard_s = now
        out: list[Update] = []
        for _ in range(MAX_CHAINED_STEPS):
            updates = self.replanner.step(now)
            out.extend(updates)
            if not (updates and self.replanner.has_work):
                break
        return out
