"""The speed caps on late or slow maps and on the camera's range (avoidd.mission.map_cap) as
tables, and in a leg's flight: they join the other caps, the pilot hears once when the map
cap starts and ends to bind, and the GCS hears which cap binds."""

from __future__ import annotations

import math

import pytest
from flight_fakes import QueuedPlanning, RecordingPort

from avoidd.mavlink.vehicle_state import LocalPosition, Stamped, VehicleState
from avoidd.mission.leg_flight import LegFlight
from avoidd.mission.map_cap import MIN_CAP_M_S, MapPace, map_speed_cap, range_speed_cap
from avoidd.mission.settings import SequencerSettings
from avoidd.planning.base import Path
from avoidd.planning.replanner import FreeUpdate, PathUpdate, Update

INF = math.inf
BUDGET_M, BRAKE = 1.5, 2.0

CAPS: list[tuple[str, float, float, float, float, float]] = [
    # id, blind_s, free_ahead_m, budget_m, brake_m_s2, cap
    ("healthy maps, open space", 0.2, INF, BUDGET_M, BRAKE, 7.5),
    ("healthy maps, 4 m seen free", 0.2, 4.0, BUDGET_M, BRAKE, 3.620),
    ("starved: 1 s blind, open space", 1.0, INF, BUDGET_M, BRAKE, 1.5),
    ("starved: 1 s blind, 4 m free, budget binds", 1.0, 4.0, BUDGET_M, BRAKE, 1.5),
    ("starved: 1 s blind, 2 m free, free space binds", 1.0, 2.0, BUDGET_M, BRAKE, 1.464),
    ("3 s blind", 3.0, INF, BUDGET_M, BRAKE, 0.5),
    ("nothing blind", 0.0, INF, BUDGET_M, BRAKE, INF),
    ("nothing seen free ahead: the floor", 0.5, 0.0, BUDGET_M, BRAKE, MIN_CAP_M_S),
    ("behind the seen limit counts as none", 0.5, -1.0, BUDGET_M, BRAKE, MIN_CAP_M_S),
    ("no budget: no cap", 5.0, 0.5, 0.0, BRAKE, INF),
    ("NaN blind fails closed", math.nan, INF, BUDGET_M, BRAKE, MIN_CAP_M_S),
    ("NaN free fails closed", 0.5, math.nan, BUDGET_M, BRAKE, MIN_CAP_M_S),
]


@pytest.mark.parametrize(("blind_s", "free_m", "budget_m", "brake", "cap"),
                         [row[1:] for row in CAPS], ids=[row[0] for row in CAPS])
def test_the_cap(blind_s, free_m, budget_m, brake, cap) -> None:
    got = map_speed_cap(blind_s, free_m, budget_m, brake)
    assert got == pytest.approx(cap, abs=1e-3)
    if MIN_CAP_M_S < got < INF:  # what it promises, at the cap: within the budget and free
        assert got * blind_s <= budget_m + 1e-9
        assert got * blind_s + got * got / (2 * brake) <= free_m + 1e-9


RANGE_CAPS: list[tuple[str, float, float, float, float]] = [
    # id, blind_s, reach_m, brake_m_s2, cap
    ("a D435's 5 m less the box and margin, maps on time", 0.25, 3.93, BRAKE, 3.496),
    ("nothing blind: the stopping distance alone", 0.0, 3.93, BRAKE, 3.965),
    ("a longer reach allows more", 0.25, 8.0, BRAKE, 5.179),
    ("no reach: the floor", 0.25, 0.0, BRAKE, MIN_CAP_M_S),
    ("no camera: no cap", 0.25, INF, BRAKE, INF),
    ("NaN blind fails closed", math.nan, 3.93, BRAKE, MIN_CAP_M_S),
    ("NaN reach fails closed", 0.25, math.nan, BRAKE, MIN_CAP_M_S),
]


@pytest.mark.parametrize(("blind_s", "reach_m", "brake", "cap"),
                         [row[1:] for row in RANGE_CAPS], ids=[row[0] for row in RANGE_CAPS])
def test_the_range_cap(blind_s, reach_m, brake, cap) -> None:
    got = range_speed_cap(blind_s, reach_m, brake)
    assert got == pytest.approx(cap, abs=1e-3)
    if MIN_CAP_M_S < got < INF:  # at the cap, blind then braked, it stops within the reach
        assert got * blind_s + got * got / (2 * brake) == pytest.approx(reach_m)


BLIND: list[tuple[str, float, float, float, float]] = [
    # id, seen_t_s, age_s when acted on, period_s, now -> blind_s
    ("just acted on", 9.7, 0.3, 0.5, 10.0, 0.8),
    ("next map not yet due", 9.7, 0.3, 0.5, 10.4, 0.8),
    ("next map late: its age now", 9.7, 0.3, 0.5, 11.0, 1.3),
    ("first map: no period yet", 9.9, 0.1, 0.0, 10.0, 0.1),
    ("a frame stamped ahead of the clock", 10.2, 0.0, 0.1, 10.0, 0.1),
]


@pytest.mark.parametrize(("seen_t_s", "age_s", "period_s", "now", "blind_s"),
                         [row[1:] for row in BLIND], ids=[row[0] for row in BLIND])
def test_blind_time(seen_t_s, age_s, period_s, now, blind_s) -> None:
    assert MapPace(seen_t_s, age_s, period_s, INF).blind_s(now) == pytest.approx(blind_s)


# -- in a leg's flight -----------------------------------------------------------------------

HERE = (0.0, 0.0, -2.0)
GOAL = (30.0, 0.0, -2.0)
STEP_S = 0.05


class Planning(QueuedPlanning):
    """Hands out `batches[k]` at tick k (the first answers the request)."""

    def __init__(self, batches: dict[int, list[Update]]) -> None:
        super().__init__()
        self.batches = batches
        self.tick = 0

    def request(self, leg_id: int, start, goal, now: float) -> None:
        pass

    def poll(self, now: float) -> list[Update]:
        self.tick = round(now / STEP_S)
        return self.batches.pop(self.tick, [])


def _fly(batches: dict[int, list[Update]], ticks: int,
         settings: SequencerSettings | None = None) -> tuple[RecordingPort, list[float]]:
    """Fly the leg for `ticks`, the vehicle always at the reference and at its velocity; the
    speeds asked for."""
    port = RecordingPort()
    flight = LegFlight(settings or SequencerSettings(), Planning(batches), port)
    here, velocity, speeds = HERE, (0.0, 0.0, 0.0), []
    for k in range(ticks):
        now = k * STEP_S
        state = VehicleState()
        state.position = Stamped(LocalPosition(int(now * 1000), *here, *velocity), now)
        flight.fly_to(GOAL, state, now, STEP_S, 0.0, seq=2)
        sp = port.setpoints[-1]
        if sp.velocity_ned is not None:
            speeds.append(math.hypot(*sp.velocity_ned[:2]))
        here = sp.position_ned or here
        velocity = sp.velocity_ned or (0.0, 0.0, 0.0)
    return port, speeds


PATH = Path((HERE, GOAL), "straight")


def _maps(*spans: tuple[range, float, float]) -> dict[int, list[Update]]:
    """The path at tick 0, then per (ticks, age_s, period_s) a map at each of those ticks,
    that old and that far apart; the path's map is like the first span's."""
    _, age, period = spans[0]
    batches: dict[int, list[Update]] = {
        0: [PathUpdate(1, 1, PATH, "new", INF, True, -age, 0.0, seen_t_s=-age,
                       map_period_s=period)]}
    for ticks, age, period in spans:
        for k in ticks:
            t = k * STEP_S
            batches[k] = [FreeUpdate(1, 1, INF, t - age, seen_t_s=t - age,
                                     map_period_s=period)]
    return batches


def _starved_then_on_time() -> dict[int, list[Update]]:
    """Maps 0.5 s apart and 0.5 s old (1 s blind: 1.5 m/s), then, from tick 100, maps
    0.1 s apart and 0.05 s old again."""
    return _maps((range(10, 100, 10), 0.5, 0.5), (range(100, 160, 2), 0.05, 0.1))


def test_slow_maps_cap_the_speed_and_the_pilot_hears_it_once_each_way() -> None:
    port, speeds = _fly(_starved_then_on_time(), 160)
    assert max(speeds[40:100]) <= 1.5 + 1e-6  # 1.5 m blind at most
    assert max(speeds[40:100]) > 1.4  # and no slower than that: it cruises at the cap
    assert max(speeds[140:]) > 2.9  # on time again: the mission's 3 m/s
    assert port.texts == ["maps slow (1.00 s blind): speed 1.5 m/s",
                          "maps on time again: full speed"]


def test_a_late_map_slows_the_vehicle_as_it_ages() -> None:
    """One map, then none: the blind time is the map's age now, and the speed falls."""
    batches: dict[int, list[Update]] = {
        0: [PathUpdate(1, 1, PATH, "new", INF, True, -0.05, 0.0, seen_t_s=-0.05,
                       map_period_s=0.1)]}
    _, speeds = _fly(batches, 80)
    for k in (30, 50, 79):  # the speed asked for at tick k, the map then k * STEP_S + 0.05 old
        assert speeds[k] == pytest.approx(BUDGET_M / (k * STEP_S + 0.05), rel=0.05)


def test_no_budget_no_cap_and_thesis_mode_flies_no_speed() -> None:
    for settings in (SequencerSettings(map_budget_m=0.0), SequencerSettings(mode="thesis")):
        port, speeds = _fly(_starved_then_on_time(), 100, settings)
        assert port.texts == []
    port, speeds = _fly(_starved_then_on_time(), 100, SequencerSettings(map_budget_m=0.0))
    assert max(speeds[40:100]) > 2.9


def test_a_cruise_faster_than_the_camera_can_stop_in_is_capped_and_the_gcs_told_why() -> None:
    settings = SequencerSettings(cruise_speed_m_s=6.0, camera_reach_m=3.93)
    port, speeds = _fly(_on_time(), 160, settings)
    assert max(speeds[100:]) == pytest.approx(range_speed_cap(0.15, 3.93, BRAKE), abs=0.05)
    flight = LegFlight(settings, Planning(_on_time()), RecordingPort())
    assert flight.speed_limit(0.0) == (pytest.approx(3.965, abs=1e-3), "range")
    slow = LegFlight(SequencerSettings(camera_reach_m=3.93), Planning({}), RecordingPort())
    assert slow.speed_limit(0.0) == (3.0, "mission")  # the shipped 3 m/s fits: no cap


def test_a_cruise_held_by_the_camera_is_not_told_as_slow_maps() -> None:
    """Maps 0.3 s blind allow 5 m/s: slow for a 6 m/s cruise, but the camera's range holds
    the vehicle below that anyway, so the pilot hears nothing of maps."""
    def batches() -> dict[int, list[Update]]:  # each flight takes its batches as it goes
        return _maps((range(2, 160, 2), 0.2, 0.1))

    port, _ = _fly(batches(), 160, SequencerSettings(cruise_speed_m_s=6.0, camera_reach_m=3.93))
    assert port.texts == []
    port, _ = _fly(batches(), 160, SequencerSettings(cruise_speed_m_s=6.0))
    assert port.texts == ["maps slow (0.30 s blind): speed 5.0 m/s"]  # without the range cap


def _on_time() -> dict[int, list[Update]]:
    """Maps 0.1 s apart and 0.05 s old (0.15 s blind)."""
    return _maps((range(2, 160, 2), 0.05, 0.1))
