"""Flying one leg: what planning's answers do to the vehicle, what the pilot reads, and what
an observer hears (the simulator's report keeps it; without one nothing is kept)."""

from __future__ import annotations

import pytest
from flight_fakes import QueuedPlanning, RecordingPort

from avoidd.mavlink.vehicle_state import LocalPosition, Stamped, VehicleState
from avoidd.mission.leg_flight import LegFlight
from avoidd.mission.settings import SequencerSettings
from avoidd.planning.base import FailureKind, Path, PlanningFailure
from avoidd.planning.replanner import FreeUpdate, PathUpdate, PlanFailed, Update
from avoidd.sim.flight_log import FlightLog

HERE = (0.0, 0.0, -2.0)
GOAL = (10.0, 0.0, -2.0)


class Planning(QueuedPlanning):
    """Answers each request with the updates queued in `answers`."""

    def __init__(self, answers: list[list[Update]]) -> None:
        super().__init__()
        self.answers = answers

    def request(self, leg_id: int, start, goal, now: float) -> None:
        self._due = self.answers.pop(0) if self.answers else []


def _state(now: float) -> VehicleState:
    state = VehicleState()
    state.position = Stamped(LocalPosition(int(now * 1000), *HERE, 0.0, 0.0, 0.0), now)
    return state


def _fly(flight: LegFlight, ticks: int) -> None:
    for k in range(ticks):
        now = k * 0.05
        flight.fly_to(GOAL, _state(now), now, 0.05, 0.0, seq=2)


@pytest.mark.parametrize("kind", list(FailureKind))
def test_a_failure_of_any_kind_holds_and_names_the_kind(kind: FailureKind) -> None:
    port, log = RecordingPort(), FlightLog()
    planning = Planning([[PlanFailed(1, PlanningFailure(kind, "walled in"), None)]])
    _fly(LegFlight(SequencerSettings(), planning, port, log), 3)
    assert port.texts == [f"no path ({kind.value}): walled in: holding"]
    assert port.setpoints and all(sp.position_ned == HERE for sp in port.setpoints)  # held
    assert log.failures == 1


def test_the_observer_hears_the_replan_its_latency_and_the_brake() -> None:
    path = Path((HERE, GOAL), "straight")
    answers: list[list[Update]] = [[
        PathUpdate(1, 1, path, "blocked", 10.0, True, -0.1, 0.0),
        FreeUpdate(1, 1, 2.0, -0.05, blocked=True)]]
    log = FlightLog()
    _fly(LegFlight(SequencerSettings(), Planning(answers), RecordingPort(), log), 3)
    (t, points, reason), = log.paths
    assert (points, reason, log.replans) == (path.points, "blocked", 1)
    # Both came in the tick after the request (0.05 s): the latencies are from their maps.
    assert log.latencies_s == pytest.approx([0.15])
    assert log.brake_latencies_s == pytest.approx([0.10]) and log.brakes_s == [t]


@pytest.mark.parametrize("speed, brakes", [(3.0, 1), (1.0, 0)])
def test_a_mover_cap_below_the_vehicles_speed_is_a_brake(speed: float, brakes: int) -> None:
    """A candidate mover caps the cruise: that slows a vehicle flying faster than the cap
    (a reaction, as a yield is), and does nothing to one already slower."""
    path = Path((HERE, GOAL), "straight")
    answers: list[list[Update]] = [[
        PathUpdate(1, 1, path, "new", 10.0, True, -0.1, 0.0),
        FreeUpdate(1, 1, 10.0, -0.05, speed_cap_m_s=2.0),
        FreeUpdate(1, 1, 10.0, -0.04, speed_cap_m_s=2.0)]]
    log = FlightLog()
    flight = LegFlight(SequencerSettings(), Planning(answers), RecordingPort(), log)
    for k in range(3):
        state = _state(k * 0.05)
        state.position = Stamped(LocalPosition(k * 50, *HERE, speed, 0.0, 0.0), k * 0.05)
        flight.fly_to(GOAL, state, k * 0.05, 0.05, 0.0, seq=2)
    assert len(log.brakes_s) == brakes


def test_without_an_observer_the_leg_flies_the_same() -> None:
    path = Path((HERE, GOAL), "straight")
    ports = []
    for observer in (FlightLog(), None):
        port = RecordingPort()
        answers: list[list[Update]] = [[PathUpdate(1, 1, path, "blocked", 10.0, True, -0.1,
                                                   0.0)]]
        _fly(LegFlight(SequencerSettings(), Planning(answers), port, observer), 5)
        ports.append(port)
    assert ports[0].setpoints == ports[1].setpoints and len(ports[0].setpoints) == 5


def test_the_reference_is_held_near_the_vehicles_speed() -> None:
    # The vehicle reports no speed: the reference crawls at 0.5 m/s above it (plus a step of
    # acceleration) instead of running off at 2 m/s^2, unless the limit is lifted.
    path = Path((HERE, GOAL), "straight")
    top = []
    for excess in (0.5, float("inf")):
        port = RecordingPort()
        answers: list[list[Update]] = [[PathUpdate(1, 1, path, "blocked", 10.0, True, -0.1,
                                                   0.0)]]
        _fly(LegFlight(SequencerSettings(speed_excess_m_s=excess), Planning(answers), port,
                       None), 20)
        top.append(max(sp.velocity_ned[0] for sp in port.setpoints))
    assert top[0] == pytest.approx(0.6) and top[1] > 1.5
