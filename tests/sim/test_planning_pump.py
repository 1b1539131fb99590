"""The in-memory planner's timing, which must be the planner process's: a step's results go
out when the step ends, and a step that leaves work is followed at once by the next."""

from __future__ import annotations

from avoidd.planning.compute import ModelMeter
from avoidd.sim.planning_pump import SimulatedPlanning


class _Steps:
    """A Replanner stand-in: each step costs its modelled time and returns its updates."""

    def __init__(self, steps: list[tuple[float, list[str]]]) -> None:
        self.meter = ModelMeter()
        self.interrupt = None
        self._steps = list(steps)
        self.started_at: list[float] = []
        self._map = False

    @property
    def has_work(self) -> bool:
        return bool(self._steps) and (self._map or len(self.started_at) > 0)

    def on_map(self, export) -> None:
        self._map = True

    def step(self, now: float) -> list[str]:
        if not self._steps:
            return []  # as the Replanner: nothing pending, nothing done
        self.started_at.append(now)
        cost_s, updates = self._steps.pop(0)
        self.meter.polls += round(cost_s / 1e-6)  # POLL_S: one microsecond each
        return updates


def _planning(steps, next_map_s: float) -> tuple[SimulatedPlanning, _Steps]:
    replanner = _Steps(steps)
    planning = SimulatedPlanning(replanner, simulate_compute=True)  # type: ignore[arg-type]
    planning.expect_map(next_map_s)
    return planning, replanner


def test_the_brake_goes_out_when_its_step_ends_and_the_replan_follows_at_once():
    planning, replanner = _planning([(0.010, ["brake"]), (0.030, ["path"])], next_map_s=0.1)
    planning.submit_map(object(), 0.0)  # type: ignore[arg-type]
    assert replanner.started_at == [0.0, 0.010]  # no wait for the brake to be collected
    assert not planning.ready(0.005) and planning.poll(0.005) == []
    assert planning.ready(0.010) and planning.poll(0.010) == ["brake"]
    assert not planning.ready(0.039)
    assert planning.poll(0.040) == ["path"]


def test_the_chain_stops_where_the_next_map_is_due():
    planning, replanner = _planning([(0.010, ["brake"]), (0.030, ["path"])], next_map_s=0.005)
    planning.submit_map(object(), 0.0)  # type: ignore[arg-type]
    assert replanner.started_at == [0.0]  # the next map comes first
    assert planning.poll(0.010) == ["brake"]  # ... and the loop goes on from there
    assert replanner.started_at == [0.0, 0.010]
    assert planning.poll(0.040) == ["path"]
