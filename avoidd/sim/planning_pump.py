"""The planner process as the in-memory simulator runs it: the Replanner in the caller's
process, with `simulate_compute`, so a plan that took 40 ms of compute time reaches the
vehicle 40 ms of simulated time later, as it would from the planner process. Compute time is
what the Replanner's meter says: wall time, or the modelled time that makes simulated flights
repeatable (avoidd.planning.compute).

It answers to the companion's planner health check as the planner process does (`alive`,
`last_heard_s`, `restart`), and carries the faults the fault suite injects, which no product
class does: a planner gone silent (`down`) until the companion restarts it, and one starved
of CPU (`slowdown`)."""

from __future__ import annotations

import math

from avoidd.geometry import NED
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.replanner import Replanner, Update
from avoidd.planning.service import MAX_CHAINED_STEPS, InlinePlanning


class SimulatedPlanning(InlinePlanning):
    def __init__(self, replanner: Replanner, simulate_compute: bool = False,
                 now: float = 0.0, restart_s: float = 1.0) -> None:
        """`now`: when it was made (it answers from then on); `restart_s`: how long a
        restarted planner takes to answer, as a new process loading OMPL does."""
        super().__init__(replanner, now)
        self.simulate_compute = simulate_compute
        self._busy_until = -1.0
        self._pending: list[tuple[float, Update]] = []  # (out from, update)
        self._next_map_s = math.inf
        self.compute_s_total = 0.0
        self.down = False  # a fault: the planner is gone, and says nothing until restarted
        # A fault: the planner gets a share of a starved CPU, so each step takes this many
        # times its compute time (with `simulate_compute`).
        self.slowdown = 1.0
        self.restart_s = restart_s
        self._starting = False
        self._up_at_s = -math.inf

    @property
    def alive(self) -> bool:
        return not self.down

    def restart(self) -> None:
        """A new planner in place of a dead one: what the old one owed is dropped (the
        sequencer plans its leg anew), and it answers `restart_s` after its first call."""
        super().restart()
        self.down = False
        self._pending = []
        self._busy_until = -1.0
        self._heard_s = None
        self._starting = True

    def _up(self, now: float) -> bool:
        """Whether it runs at `now`. Its loop goes round, and is heard, whenever it is not
        busy with a plan (a solve holds the planner process's loop as long)."""
        if self.down:
            return False
        if self._starting:
            self._starting = False
            self._up_at_s = now + self.restart_s
        if now < self._up_at_s:
            return False
        if now >= self._busy_until:
            self._heard_s = now
        return True

    def expect_map(self, at_s: float) -> None:
        """The next map arrives at `at_s`: work still running then is cut short where it
        can be (a refinement), as the planner process cuts it when a map waits."""
        self._next_map_s = at_s

    def submit_map(self, export: MapExport, now: float) -> None:
        """A new map: work on it now, as the planner process would on its arrival."""
        if self.down:
            return
        self.replanner.on_map(export)
        self._work(now)

    def request(self, leg_id: int, start: NED, goal: NED, now: float) -> None:
        """While down it is lost; while restarting it waits, as in the new process's inbox."""
        if self.down:
            return
        self.replanner.request(leg_id, start, goal)
        self._work(now)

    def cancel(self) -> None:
        self.replanner.cancel()
        self._pending = []

    def progress(self, reference: NED, vehicle: NED, velocity: NED, now: float) -> None:
        if not self.down:
            self.replanner.progress(reference, vehicle, velocity, now)

    def ready(self, now: float) -> bool:
        """Updates wait to be collected (the caller may act on them before its next tick).
        Asked every simulator step, it also starts waiting work the moment the planner is
        free, as the planner process's loop would."""
        if not self._up(now):
            return False
        if now >= self._busy_until and self.replanner.has_work:
            self._work(now)
        return any(at <= now for at, _ in self._pending)

    def poll(self, now: float) -> list[Update]:
        """What is out by `now`: a result goes out when its step ends, as the planner
        process puts it in its outbox, even while the next step runs."""
        if not self._up(now):
            return []
        out = [u for at, u in self._pending if at <= now]
        self._pending = [(at, u) for at, u in self._pending if at > now]
        self._work(now)
        if not self.simulate_compute:
            out, self._pending = out + [u for _, u in self._pending], []
        return out

    def _work(self, now: float) -> None:
        """Run the Replanner if it is free; with `simulate_compute` it stays busy, and each
        step's results wait, for the compute time the work took. A step that leaves work
        (the replan after a brake, a refinement) is followed at once by the next, as in the
        planner process's loop, until the next map is due."""
        if not self._up(now) or now < self._busy_until:
            return
        meter = self.replanner.meter
        started = meter.now()
        if self.simulate_compute:
            due = self._next_map_s
            slow = self.slowdown
            self.replanner.interrupt = lambda: now + (meter.now() - started) * slow >= due
        at = now
        for _ in range(MAX_CHAINED_STEPS):
            began = meter.now()
            updates = self.replanner.step(at)
            spent = meter.now() - began
            self.compute_s_total += spent
            if self.simulate_compute:
                at += spent * self.slowdown
            self._pending.extend((at, u) for u in updates)
            if not (self.simulate_compute and updates and self.replanner.has_work
                    and at < self._next_map_s):
                break
        if self.simulate_compute:
            self._busy_until = at
