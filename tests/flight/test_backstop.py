"""The autopilot as a backstop, flown in memory: the straight-line planner, given no map (no
avoidance of ours), flies a mission straight at a wall while the on-board perception streams
OBSTACLE_DISTANCE from the simulated D435 to the simulated Copter's simple avoidance.

The companion sends every new sector set of the in-memory perception on its session, as the
daemon does with its perception process's."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from avoidd.config import default_config
from avoidd.geo import GeoPoint, ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import airborne, clearance
from avoidd.sim.in_memory import Flight, make_flight
from avoidd.sim.options import SimOptions
from avoidd.sim.planning_pump import SimulatedPlanning
from avoidd.sim.scenario import scenario_config
from avoidd.sim.world import World
from avoidd.sim.world_file import parse_world_text

HOME = GeoPoint(45.0628, 7.6590, 240.0)
WALL_N = 8.0  # the wall's near face
MARGIN_M = 0.7
AIRFRAME = airframe_half_m(default_config())


def _world(tmp_path: Path) -> World:
    text = "\n".join([
        "name: wall",
        f"home: {{lat_deg: {HOME.lat_deg}, lon_deg: {HOME.lon_deg}, alt_m: {HOME.alt_m}}}",
        "floor: true",
        "obstacles:",
        f"  - {{type: box, center_ned: [{WALL_N + 0.2}, 0.0, -1.5], size_m: [0.4, 6.0, 3.0],"
        " yaw_deg: 0}",
    ])
    return World(parse_world_text(text + "\n", tmp_path / "wall.yaml"))


def _items() -> list[MissionItem]:
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    goal = ned_to_geo(HOME, 16.0, 0.0, 0.0)
    return [
        MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                    x=round(HOME.lat_deg * 1e7), y=round(HOME.lon_deg * 1e7), z=HOME.alt_m),
        MissionItem(1, rel, mavlink.MAV_CMD_NAV_TAKEOFF, z=1.5),
        MissionItem(2, rel, mavlink.MAV_CMD_NAV_WAYPOINT, x=round(goal.lat_deg * 1e7),
                    y=round(goal.lon_deg * 1e7), z=1.5),
        MissionItem(3, rel, mavlink.MAV_CMD_NAV_LAND),
    ]


def _stream_backstop(flight: Flight) -> list[int]:
    """Record each sector set the companion sends as OBSTACLE_DISTANCE (make_flight wires
    the in-memory perception to it, as the daemon's tick loop does); returns their seqs."""
    sent: list[int] = []
    companion = flight.companion
    send = companion.on_obstacle_sectors

    def recorded(sectors) -> None:
        sent.append(sectors.seq)
        send(sectors)

    companion.on_obstacle_sectors = recorded
    return sent


def _fly_at_the_wall(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                     target: str = "position_velocity",
                     **avoid) -> tuple[Flight, list[int]]:
    base = default_config()
    config = scenario_config("smooth", dataclasses.replace(
        base, planning=dataclasses.replace(base.planning, planner="straight_line"),
        guidance=dataclasses.replace(base.guidance, target=target)))
    options = SimOptions(home=HOME, ekf_ready_s=2.0, avoid_enable=True, avoid_margin_m=MARGIN_M,
                         proximity_filter_hz=0.0, **avoid)
    # No map reaches the planner, not even perception's first (empty) one: nothing of ours
    # slows the vehicle for the wall (the speed cap to seen-free space would), so what
    # stops it, if anything, is the autopilot.
    monkeypatch.setattr(SimulatedPlanning, "submit_map", lambda self, export, now: None)
    flight = make_flight(config=config, options=options, world=_world(tmp_path))
    sent = _stream_backstop(flight)
    flight.upload(_items())
    flight.start()
    flight.harness.run_until(lambda: flight.sim.truth.north_m > WALL_N + 1.0, 15.0)
    return flight, sent


def test_position_targets_fly_through_the_backstop_as_in_ardupilot(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # avoidd streams position + velocity targets, which ArduPilot's GUIDED does not limit.
    flight, sent = _fly_at_the_wall(tmp_path, monkeypatch)
    assert len(sent) > 20
    assert clearance(flight.sim.track, flight.world, AIRFRAME).collided


def test_limited_targets_stop_short_of_the_wall(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # What the stream does where simple avoidance applies (see avoidd.sim.proximity).
    flight, sent = _fly_at_the_wall(tmp_path, monkeypatch, avoid_position_targets=True)
    track = airborne(flight.sim.track)
    furthest = max(s.north_m for s in track)
    assert WALL_N - MARGIN_M - 0.6 < furthest <= WALL_N - MARGIN_M + 0.1
    seen = clearance(flight.sim.track, flight.world, AIRFRAME)
    assert 0.2 < seen.min_m < 0.7  # the airframe stopped about the margin less its half
    t_s = [s.t_s for s in flight.sim.track]
    rate_hz = len(sent) / (t_s[-1] - t_s[0])
    assert rate_hz >= 9.0  # OBSTACLE_DISTANCE at about 10 Hz from a 15 fps camera


def test_velocity_targets_are_stopped_by_the_backstop_in_guided(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # guidance.target velocity: the same flight as velocity targets, which ArduPilot's
    # GUIDED does limit, so the backstop stops the vehicle with no avoidance of ours.
    flight, sent = _fly_at_the_wall(tmp_path, monkeypatch, target="velocity")
    assert len(sent) > 20
    assert flight.sim.autopilot.behaviour.submode.value == "velocity"
    seen = clearance(flight.sim.track, flight.world, AIRFRAME)
    assert not seen.collided and seen.min_m > 0.0
    track = airborne(flight.sim.track)
    furthest = max(s.north_m for s in track)
    # It flew up to the margin (not held far off) and no further.
    assert WALL_N - MARGIN_M - 1.0 < furthest <= WALL_N - MARGIN_M + 0.1
    assert flight.sim.truth.armed and not flight.sim.truth.landed
