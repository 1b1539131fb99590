"""The failsafe ladder in flight (avoidd.safety.health acting through the companion): a
frozen or lost camera brakes the vehicle to a hold within 0.5 s, so does a jump of the
position estimate (which also starts a new map), a lost link stops the stream and resumes
only in GUIDED, and a daemon that dies leaves a vehicle that stops.
Flown in memory on the simulated clock; judged on the simulated vehicle's true state."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_avoidance_events import _items, _world

from avoidd.config import default_config
from avoidd.mavlink.copter import CopterMode
from avoidd.safety.health import Action
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import clearance
from avoidd.sim.guided import Submode
from avoidd.sim.harness import Pipe
from avoidd.sim.in_memory import make_flight
from avoidd.sim.options import SimOptions
from avoidd.sim.scenario import scenario_config

ALT_M = 1.5
LEG = [(16.0, 0.0)]  # one leg north, open but for a box off to the side
OBSTACLES = "- {type: box, center_ned: [8.0, 4.0, -1.0], size_m: [1.0, 1.0, 2.0], yaw_deg: 0}"
HOLD_WITHIN_S = 0.5
# GUID_TIMEOUT as the README asks: the velocity feed-forward of the last position target
# stops moving it this soon after the stream ends (ArduPilot's default is 3 s).
README_AUTOPILOT = SimOptions(ekf_ready_s=2.0, guid_timeout_s=0.5)


def _speed(flight) -> float:
    t = flight.sim.truth
    return math.hypot(t.vn_m_s, t.ve_m_s)


def _guided(flight):
    behaviour = flight.sim.autopilot.behaviour
    return behaviour if hasattr(behaviour, "submode") else None


def _cruising(tmp_path, options: SimOptions | None = None, world=True, **pipes):
    """A flight with the camera on board, flying north at cruise speed."""
    f = make_flight(config=scenario_config("smooth"), options=options,
                    world=_world(OBSTACLES, tmp_path) if world else None, **pipes)
    f.upload(_items(LEG, ALT_M))
    f.start()
    assert f.harness.run_until(lambda: _speed(f) > 2.0, 60), f.texts()
    return f


@pytest.mark.parametrize(("fault", "reason"), [("freeze", "camera frozen"),
                                                ("drop", "camera lost")])
def test_a_camera_fault_brakes_to_a_hold_within_half_a_second(tmp_path, fault, reason):
    f = _cruising(tmp_path)
    f.onboard.fault = fault
    t0 = f.harness.now
    # The hold is a zero-velocity target: the autopilot's velocity controller brakes.
    assert f.harness.run_until(lambda: _guided(f).submode is Submode.VELOCITY, 2.0)
    assert f.harness.now - t0 <= HOLD_WITHIN_S
    assert f.companion.health.action is Action.HOLD
    assert f.harness.run_until(lambda: _speed(f) < 0.1, 5.0), "never came to rest"
    f.harness.run_for(2.0)
    assert _speed(f) < 0.2, "the hold did not hold"
    assert any(reason in t for t in f.texts()), f.texts()
    # Frames again: the mission goes on, planned anew, and ends where it should.
    f.onboard.fault = None
    f.fly_to_end(120)
    assert any("healthy again" in t for t in f.texts())
    assert f.misses()[-1] < 0.5
    assert clearance(f.sim.track, f.world, airframe_half_m(default_config())).min_m > 0.0


def test_a_gps_jump_holds_starts_a_new_map_and_the_mission_goes_on(tmp_path):
    """The estimate jumps 2 m east, toward the box, for 3 s and then back. Flying on would
    steer the vehicle 2 m west to follow a path planned in the old frame; it must hold
    instead, without moving off its track, and fly on when the jump has settled (on the
    jumped estimate: nothing tells which fix is the true one, and the new map is made in
    the frame the vehicle now flies in)."""
    f = _cruising(tmp_path, options=README_AUTOPILOT)
    estimator = f.sim.autopilot.estimator
    t0 = f.harness.now
    estimator.glitch_ned = np.array([0.0, 2.0, 0.0])
    assert f.harness.run_until(lambda: _guided(f).submode is Submode.VELOCITY, 2.0)
    assert f.harness.now - t0 <= HOLD_WITHIN_S
    assert any("pose jumped" in t for t in f.texts()), f.texts()
    assert f.onboard.pipeline.stats.map_resets == 1
    settle_s = f.companion.config.safety.pose_settle_s
    assert f.harness.run_until(lambda: f.companion.health.ok, settle_s + 0.5)
    assert f.harness.now - t0 >= settle_s
    held = np.array([s.east_m for s in f.sim.track if s.t_s >= t0])
    assert np.abs(held).max() < 0.2, "flown off the track to undo the jump"
    f.harness.run_for(3.0 - (f.harness.now - t0))
    estimator.glitch_ned = np.zeros(3)
    f.fly_to_end(120)
    assert f.onboard.pipeline.stats.map_resets == 2
    assert f.companion.pose_jumps.epoch == 2
    assert f.misses()[-1] < 0.5
    assert clearance(f.sim.track, f.world, airframe_half_m(default_config())).min_m > 0.0


def test_a_lost_link_stops_the_stream_and_guided_resumes_it(tmp_path):
    up, down = Pipe(), Pipe()
    f = _cruising(tmp_path, options=README_AUTOPILOT, world=False, up=up, down=down)
    cut = lambda msg: True  # noqa: E731
    up.drop = down.drop = cut
    received = f.sim.autopilot.behaviour._last_setpoint_s
    f.harness.run_for(2.5)
    assert f.companion.health.action is Action.STOP_STREAMING
    # Nothing arrives anyway while the link is down; the vehicle stops at its last target.
    assert f.sim.autopilot.behaviour._last_setpoint_s == received
    assert f.harness.run_until(lambda: _speed(f) < 0.1, 5.0)
    up.drop = down.drop = None
    assert f.harness.run_until(lambda: f.companion.health.action is Action.OK, 3.0)
    f.fly_to_end(120)
    assert f.misses()[-1] < 0.5


def test_after_a_lost_link_only_the_pilot_selecting_guided_resumes(tmp_path):
    up, down = Pipe(), Pipe()
    f = _cruising(tmp_path, options=README_AUTOPILOT, world=False, up=up, down=down)
    up.drop = down.drop = lambda msg: True
    f.harness.run_for(2.5)
    f.gcs.set_mode(CopterMode.LOITER, f.harness.now)  # the pilot takes over meanwhile
    f.harness.run_for(1.0)
    up.drop = down.drop = None
    f.harness.run_for(3.0)
    assert f.gcs.vehicle_mode == CopterMode.LOITER
    assert f.companion.health.action is Action.STOP_STREAMING
    assert f.companion.health.awaiting_guided
    f.gcs.set_mode(CopterMode.GUIDED, f.harness.now)
    assert f.harness.run_until(lambda: f.companion.health.action is Action.OK, 3.0)
    f.fly_to_end(120)
    assert f.misses()[-1] < 0.5


def test_a_dead_daemon_leaves_a_vehicle_that_stops_and_a_new_one_waits_for_guided(tmp_path):
    options = README_AUTOPILOT
    f = _cruising(tmp_path, options=options, world=False)
    t = f.sim.truth
    v = _speed(f)
    start = (t.north_m, t.east_m)
    f.harness.detach(f.companion)  # kill -9: not another byte
    assert f.harness.run_until(lambda: _speed(f) < 0.05, 10.0)
    f.harness.run_for(3.0)
    end = f.sim.truth
    travel = math.hypot(end.north_m - start[0], end.east_m - start[1])
    limits = f.sim.autopilot.limits
    stopping_m = v * options.guid_timeout_s + v * v / (2 * 0.5 * limits.accel_m_s2)
    lead_m = scenario_config("smooth").guidance.max_lead_m
    assert travel <= stopping_m + lead_m, (travel, stopping_m)
    assert _speed(f) < 0.05 and f.sim.truth.armed
    # systemd starts the daemon again: it finds the vehicle flying in GUIDED and waits.
    from avoidd.companion import Companion
    from avoidd.sim.in_memory import blind_config

    again = Companion(blind_config(scenario_config("smooth")), f.harness.now, observer=f.log)
    f.harness.attach(again)
    f.companion = again
    before = f.sim.autopilot.behaviour._last_setpoint_s
    f.harness.run_for(5.0)
    assert again.link_up
    assert f.sim.autopilot.behaviour._last_setpoint_s == before, "it took over by itself"
    assert any("select GUIDED again" in t for t in f.texts()), f.texts()
    f.gcs.set_mode(CopterMode.LOITER, f.harness.now)
    f.harness.run_for(1.0)
    f.gcs.set_mode(CopterMode.GUIDED, f.harness.now)
    f.fly_to_end(120)
    assert f.misses()[-1] < 0.5


def test_brake_mode_hold_pauses_until_the_pilot_selects_guided(tmp_path):
    config = scenario_config("smooth")
    config = replace(config, safety=replace(config.safety, hold_kind="brake"))
    f = make_flight(config=config, world=_world(OBSTACLES, tmp_path))
    f.upload(_items(LEG, ALT_M))
    f.start()
    assert f.harness.run_until(lambda: _speed(f) > 2.0, 60)
    f.onboard.fault = "freeze"
    # The ground station learns the mode from HEARTBEAT at 1 Hz: detection (0.3 s) plus up
    # to a period of it.
    assert f.harness.run_until(lambda: f.gcs.vehicle_mode == CopterMode.BRAKE, 1.5)
    f.onboard.fault = None
    f.harness.run_for(2.0)
    assert f.gcs.vehicle_mode == CopterMode.BRAKE and _speed(f) < 0.2
    f.gcs.set_mode(CopterMode.GUIDED, f.harness.now)
    f.fly_to_end(120)
    assert f.misses()[-1] < 0.5


@pytest.mark.parametrize(("guid_timeout_s", "warned"), [(3.0, True), (0.5, False)])
def test_a_guid_timeout_longer_than_the_readme_asks_is_warned_about(guid_timeout_s, warned):
    f = make_flight(options=SimOptions(ekf_ready_s=1.0, guid_timeout_s=guid_timeout_s))
    f.harness.run_for(3.0)
    assert f.companion.session.params == {"GUID_TIMEOUT": guid_timeout_s}
    texts = [t for t in f.texts() if "GUID_TIMEOUT" in t]
    assert texts == (["avoidd: GUID_TIMEOUT 3.0 s: set 0.5"] if warned else []), texts


def test_a_hold_during_the_take_off_climb_climbs_on_after_it(tmp_path):
    """The hold replaces the autopilot's own take-off; the rest of the climb is a leg, or
    the mission would wait for that climb for ever (as it did, hovering, on a busy CPU)."""
    f = make_flight(config=scenario_config("smooth"),
                    world=_world(OBSTACLES, tmp_path))
    f.upload(_items(LEG, ALT_M))
    f.start()
    assert f.harness.run_until(lambda: -f.sim.truth.down_m > 0.5, 30), f.texts()
    f.onboard.fault = "drop"
    assert f.harness.run_until(lambda: f.companion.health.action is Action.HOLD, 2.0)
    f.harness.run_for(1.5)
    assert -f.sim.truth.down_m < ALT_M - 0.3, "the hold came too late to test the climb"
    f.onboard.fault = None
    f.fly_to_end(60)
    assert f.misses()[-1] < 0.5
