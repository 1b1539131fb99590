"""Missions are bounded: a far or high item refuses the mission with one notice naming it;
every setpoint stays inside the fence; a mission ended or emptied mid-leg holds where the
vehicle is; load notices come once per mission version, NaN or not."""

from __future__ import annotations

import dataclasses
import math

import pytest

from avoidd.config import default_config
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.fence import autopilot_fence
from avoidd.mavlink.session import _plan_of
from avoidd.mavlink.setpoints import Setpoint
from avoidd.mission.sequencer import MissionSequencer
from avoidd.mission.settings import SequencerSettings
from avoidd.mission.steps import Bounds, MissionError, Takeoff, Waypoint, check_bounds
from avoidd.sim.crafted import home_item, item_at, takeoff_item
from avoidd.sim.in_memory import make_flight

BOUNDS = Bounds(home=(0.0, 0.0, 0.0), max_leg_m=300.0, ceiling_m=30.0, radius_m=None)


@pytest.mark.parametrize("steps, words", [
    ([Takeoff(1, 5.0), Waypoint(2, (50_000.0, 0.0, -5.0), 0.0)],
     "item 2 is 50000 m from home, over mission.max_leg_m 300 m"),
    ([Waypoint(1, (200.0, 0.0, -5.0), 0.0), Waypoint(2, (200.0, 350.0, -5.0), 0.0)],
     "item 2 is 350 m from item 1, over mission.max_leg_m 300 m"),
    ([Takeoff(1, 5.0), Waypoint(2, (10.0, 0.0, -900.0), 0.0)],
     "item 2 at 900 m is above the 30 m ceiling"),
    ([Takeoff(1, 31.0)], "item 1 at 31 m is above the 30 m ceiling"),
])
def test_far_and_high_items_refuse_the_mission_naming_item_and_limit(steps, words):
    with pytest.raises(MissionError, match=words):
        check_bounds(steps, BOUNDS)


def test_the_fence_refuses_an_item_outside_it_and_near_ones_pass():
    fenced = dataclasses.replace(BOUNDS, radius_m=50.0)
    check_bounds([Waypoint(1, (30.0, 30.0, -5.0), 0.0)], fenced)
    with pytest.raises(MissionError, match="item 1 is 71 m from home, outside the 50 m fence"):
        check_bounds([Waypoint(1, (50.0, 50.0, -5.0), 0.0)], fenced)


def test_the_autopilot_fence_parameters():
    params = {"FENCE_ENABLE": 1.0, "FENCE_TYPE": 3.0, "FENCE_RADIUS": 150.0,
              "FENCE_ALT_MAX": 60.0}
    assert autopilot_fence(params) == (150.0, 60.0)
    assert autopilot_fence({**params, "FENCE_TYPE": 2.0}) == (150.0, None)
    assert autopilot_fence({**params, "FENCE_ENABLE": 0.0}) == (None, None)
    assert autopilot_fence({"FENCE_ENABLE": 1.0}) is None  # not all known yet


class _Port:
    def __init__(self) -> None:
        self.setpoints: list[Setpoint] = []
        self.texts: list[str] = []

    def set_mode(self, mode, now):
        pass

    def command(self, command, params, now):
        pass

    def statustext(self, text, severity=0):
        self.texts.append(text)

    def send_setpoint(self, sp, now):
        self.setpoints.append(sp)


def test_every_setpoint_stays_inside_the_fence_and_the_ceiling():
    port = _Port()
    seq = MissionSequencer(SequencerSettings(fence_radius_m=100.0, ceiling_m=30.0), None, port)
    seq._home_ned = (0.0, 0.0, -1.0)
    seq.set_autopilot_fence(80.0, None)  # the tighter one wins
    seq.flight.send(Setpoint((300.0, 400.0, -200.0), (3.0, 0.0, 0.0)), 0.0)
    seq.flight.send(Setpoint((10.0, 0.0, -5.0), (3.0, 0.0, 0.0)), 0.1)
    north, east, down = port.setpoints[0].position_ned
    assert math.hypot(north, east) == pytest.approx(80.0)
    assert down == pytest.approx(-31.0)
    assert port.setpoints[0].velocity_ned == (0.0, 0.0, 0.0)
    assert port.setpoints[1] == Setpoint((10.0, 0.0, -5.0), (3.0, 0.0, 0.0))  # inside: as is
    assert port.texts == ["setpoint held inside the fence"]


def test_a_50_km_waypoint_refuses_the_mission_once_and_nothing_flies():
    f = make_flight()
    f.upload([home_item(), takeoff_item(), item_at(2, 50_000.0, 0.0, 5.0),
              item_at(3, 0.0, 0.0, 5.0)])
    f.gcs.set_mode(4, f.harness.now)  # GUIDED
    f.harness.run_for(12.0)  # two mission refreshes
    refused = [t for t in f.texts() if "refused" in t]
    assert refused == ["avoidd: mission refused: item 2 is 50000 m from home, over "
                       "mission.max_leg_m 300 m"]
    assert not f.sim.setpoints_received


def test_a_home_only_mission_is_announced_once():
    f = make_flight()
    f.upload([home_item()])
    f.harness.run_for(3.0)
    assert f.texts().count("avoidd: mission loaded: 0 items") == 1


def test_a_nan_item_is_the_same_mission_on_every_download():
    """NaN != NaN: compared as dataclasses, an item with a NaN altitude made every refresh
    a changed mission, and every change re-announced its skips (the simulator refuses NaN
    uploads, so the comparison is tested where it is made)."""
    nan = dataclasses.replace(item_at(2, 5.0, 0.0, 5.0), z=math.nan)
    items = (home_item(), takeoff_item(), nan)
    again = tuple(dataclasses.replace(item) for item in items)
    assert _plan_of(items) == _plan_of(again)
    moved = again[:2] + (dataclasses.replace(again[2], x=again[2].x + 10),)
    assert _plan_of(items) != _plan_of(moved)


@pytest.mark.parametrize("target", ["position_velocity", "velocity"])
def test_a_mission_emptied_mid_leg_holds_where_the_vehicle_is(target):
    config = default_config()
    config = dataclasses.replace(config, guidance=dataclasses.replace(config.guidance,
                                                                      target=target))
    f = make_flight(config=config)
    f.upload([home_item(), takeoff_item(), item_at(2, 40.0, 0.0, 5.0), item_at(3, 0.0, 0.0, 5.0)])
    f.start()
    h = f.harness
    assert h.run_until(lambda: f.sim.truth.vn_m_s > 2.5, 60)  # cruising north
    unflyable = dataclasses.replace(item_at(2, 40.0, 0.0, 5.0), command=mavlink.MAV_CMD_DO_JUMP)
    f.gcs.upload_mission([home_item(), dataclasses.replace(unflyable, seq=1),
                          dataclasses.replace(unflyable, seq=2)], h.now)
    assert h.run_until(lambda: "avoidd: mission finished, holding position" in f.texts(), 15)
    finished = f.sim.truth
    h.run_for(5.0)
    still = f.sim.truth
    ran_on = math.hypot(still.north_m - finished.north_m, still.east_m - finished.east_m)
    assert ran_on < 3.0  # braking from 3 m/s, not flying on to a target ahead
    assert math.hypot(still.vn_m_s, still.ve_m_s) < 0.2
