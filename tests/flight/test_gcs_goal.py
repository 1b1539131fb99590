"""Goals from the GCS map (avoidd.mission.gcs_goal): a goal sent as MAVProxy's `guided` and
Mission Planner's "Fly To Here" send it is flown round the single obstacle with no collision
(judged against the true world), where the autopilot alone flies it straight into the box;
one out of bounds is refused in one line and the vehicle holds."""

from __future__ import annotations

import functools
import math

import numpy as np

from avoidd.companion import Companion
from avoidd.config import default_config
from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import clearance
from avoidd.sim.crafted import home_item, item_at, takeoff_item
from avoidd.sim.in_memory import blind_config, make_flight
from avoidd.sim.scenario import Scenario, load_scenario, scenario_config, scenario_options

MARGIN_M = default_config().planning.margin_m
GOAL_NED = (16.0, 0.0)  # beyond the 1 x 4 x 3 m box 8 m north of home
GOAL_ALT_M = 2.0


def _hovering():
    """The vehicle hovering at 2 m over home in GUIDED, its one-item mission (the take-off)
    finished, the single_obstacle world in front of it."""
    scenario = Scenario("single_obstacle", seed=0)
    config = scenario_config(scenario.mode, None)
    world, items = load_scenario(scenario, config)
    flight = make_flight(config=config, options=scenario_options(scenario, world.spec.home),
                         world=world)
    flight.upload(items[:2])
    flight.start()
    assert flight.harness.run_until(
        lambda: any("mission finished" in t for t in flight.texts()), 60), flight.texts()
    flight.harness.run_for(2.0)
    return flight, world, config


def _goal_geo(flight, north: float, east: float):
    return ned_to_geo(flight.sim.options.home, north, east, 0.0)


def _run_goal(flight, react: bool = True) -> None:
    if not react:  # the autopilot alone: avoidd never hears of the goal
        flight.companion.sequencer.on_guided_target = lambda *args: None
    goal = _goal_geo(flight, *GOAL_NED)
    flight.gcs.fly_to_here(goal.lat_deg, goal.lon_deg, GOAL_ALT_M)
    flight.harness.run_until(lambda: any("reached" in t for t in flight.texts()[-2:])
                             or (not react and _near_goal(flight, 0.5) and _still(flight)), 90)
    flight.harness.run_for(2.0)


def _near_goal(flight, within_m: float) -> bool:
    s = flight.sim.truth
    return math.hypot(s.north_m - GOAL_NED[0], s.east_m - GOAL_NED[1]) <= within_m


def _still(flight) -> bool:
    s = flight.sim.truth
    return math.hypot(s.vn_m_s, s.ve_m_s) < 0.2


@functools.cache
def _flown(react: bool):
    flight, world, config = _hovering()
    start = len(flight.sim.track)
    _run_goal(flight, react)
    seen = clearance(flight.sim.track[start:], world, airframe_half_m(config))
    return flight, seen


def test_a_goal_from_the_gcs_map_is_flown_round_the_obstacle() -> None:
    flight, seen = _flown(True)
    texts = flight.texts()
    assert flight.gcs.guided_acks[-1:] == [mavlink.MAV_MISSION_ACCEPTED]
    assert any("goal from GCS: flying to 45.06" in t for t in texts), texts
    assert any("goal from GCS reached, holding" in t for t in texts), texts
    assert _near_goal(flight, 1.0), flight.sim.truth
    assert abs(-flight.sim.truth.down_m - GOAL_ALT_M) < 0.5
    assert not seen.collided
    assert seen.min_m >= MARGIN_M, (seen.min_m, texts)


def test_the_autopilot_alone_flies_the_goal_straight_into_the_obstacle() -> None:
    """What the simulator models of ArduPilot: the same goal, unheard by avoidd, is flown
    in a straight line (so the test above fails without avoidd's part)."""
    flight, seen = _flown(False)
    assert seen.collided, seen
    assert not any("goal from GCS" in t for t in flight.texts())


def test_a_goal_above_the_ceiling_is_refused_and_the_vehicle_holds() -> None:
    flight, _, config = _hovering()
    before = flight.sim.truth
    goal = _goal_geo(flight, *GOAL_NED)
    flight.gcs.reposition(goal.lat_deg, goal.lon_deg, 100.0)  # QGC's "Go to location"
    flight.harness.run_for(10.0)
    assert flight.gcs.last_ack.get(mavlink.MAV_CMD_DO_REPOSITION) == \
        mavlink.MAV_RESULT_ACCEPTED
    refused = [t for t in flight.texts() if "goal from GCS" in t]
    ceiling = config.planning.max_altitude_m
    assert len(refused) == 1 and "refused" in refused[0] and f"{ceiling:g} m ceiling" in \
        refused[0], refused
    after = flight.sim.truth
    moved = np.linalg.norm(np.subtract((after.north_m, after.east_m, after.down_m),
                                       (before.north_m, before.east_m, before.down_m)))
    assert moved < 1.5, moved


def test_a_goal_during_a_mission_interrupts_it_and_guided_again_resumes_it() -> None:
    """Blind (straight-line planner): the pilot pauses the mission (LOITER), picks a goal
    ("Fly To Here" selects GUIDED and sends it), the vehicle flies there and holds; LOITER
    and GUIDED again resume the mission at the item it had reached."""
    flight = make_flight()
    flight.upload([home_item(), takeoff_item(1, 5.0), item_at(2, 40.0, 0.0, 5.0)])
    flight.start()
    h, gcs = flight.harness, flight.gcs
    assert h.run_until(lambda: flight.sim.truth.north_m > 10.0, 60), flight.texts()
    gcs.set_mode(CopterMode.LOITER, h.now)
    assert h.run_until(lambda: any("paused by pilot" in t for t in flight.texts()), 5)
    h.run_for(2.0)
    goal = ned_to_geo(flight.sim.options.home, 10.0, 20.0, 0.0)
    gcs.set_mode(CopterMode.GUIDED, h.now)
    gcs.fly_to_here(goal.lat_deg, goal.lon_deg, 8.0)
    assert h.run_until(lambda: any("goal from GCS reached" in t for t in flight.texts()),
                       60), flight.texts()
    s = flight.sim.truth
    assert math.dist((s.north_m, s.east_m, -s.down_m), (10.0, 20.0, 8.0)) < 1.0
    assert not any("mission resumed" in t for t in flight.texts())
    assert any("mission paused at item 2: select GUIDED again to resume it" in t
               for t in flight.texts()), flight.texts()
    gcs.set_mode(CopterMode.LOITER, h.now)
    h.run_for(1.0)
    gcs.set_mode(CopterMode.GUIDED, h.now)
    assert h.run_until(lambda: any("item 2 reached" in t for t in flight.texts()), 60), \
        flight.texts()
    assert any("mission resumed at item 2" in t for t in flight.texts())


def test_a_daemon_started_in_flight_takes_no_goal_until_guided_is_selected_again() -> None:
    """Blind: systemd restarts the daemon under the hovering vehicle; a goal from the GCS
    is the autopilot's alone (straight) until the pilot selects GUIDED again."""
    flight = make_flight()
    flight.upload([home_item(), takeoff_item(1, 5.0)])
    flight.start()
    h, gcs = flight.harness, flight.gcs
    assert h.run_until(lambda: any("mission finished" in t for t in flight.texts()), 60)
    h.detach(flight.companion)
    again = Companion(blind_config(), h.now)
    h.attach(again)
    h.run_for(3.0)
    sent = len(flight.sim.setpoints_received)
    goal = ned_to_geo(flight.sim.options.home, 10.0, 0.0, 0.0)
    gcs.fly_to_here(goal.lat_deg, goal.lon_deg, 5.0)
    h.run_for(3.0)
    assert len(flight.sim.setpoints_received) == sent, "it took over by itself"
    assert not any("goal from GCS" in t for t in flight.texts())


def test_the_thesis_modes_own_position_targets_are_never_taken_for_goals() -> None:
    """The thesis method sends positions alone, which ArduPilot reports back: a mission
    flown so is not interrupted by its own targets."""
    config = scenario_config("thesis")
    flight = make_flight(config=config)
    flight.upload([home_item(), takeoff_item(1, 5.0), item_at(2, 30.0, 0.0, 5.0),
                   item_at(3, 30.0, 20.0, 5.0), item_at(4, 30.0, 20.0, 0.0,
                                                        mavlink.MAV_CMD_NAV_LAND)])
    flight.start()
    flight.fly_to_end(120)
    texts = flight.texts()
    assert any("item 3 reached" in t for t in texts), texts
    assert not any("goal from GCS" in t for t in texts), texts
