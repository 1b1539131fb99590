"""Events that force the planner's hand, flown in memory with the simulated D435, the real
perception and the OMPL planner: an obstacle that appears across the path, a goal that
cannot be reached, a goal inside an obstacle. Judged against the true geometry."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from avoidd.config import default_config
from avoidd.geo import ned_to_geo
from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mavlink.setpoints import MASK_VELOCITY_YAW, Setpoint
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import airborne, clearance
from avoidd.sim.in_memory import FlightError, make_flight
from avoidd.sim.scenario import scenario_config
from avoidd.sim.world import World
from avoidd.sim.world_file import parse_world_text

MARGIN_M = default_config().planning.margin_m
HOME = (45.0628, 7.6590, 240.0)


def _items(waypoints_ned: list[tuple[float, float]], alt_m: float) -> list[MissionItem]:
    from avoidd.geo import GeoPoint

    home = GeoPoint(*HOME)
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                         x=round(HOME[0] * 1e7), y=round(HOME[1] * 1e7), z=HOME[2]),
             MissionItem(1, rel, mavlink.MAV_CMD_NAV_TAKEOFF, z=alt_m)]
    for n, e in waypoints_ned:
        g = ned_to_geo(home, n, e, 0.0)
        items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_WAYPOINT,
                                 x=round(g.lat_deg * 1e7), y=round(g.lon_deg * 1e7), z=alt_m))
    items.append(MissionItem(len(items), rel, mavlink.MAV_CMD_NAV_LAND))
    return items


def _world(obstacles: str, tmp_path: Path) -> World:
    lines = [line.strip() for line in obstacles.strip().splitlines()]
    text = "\n".join([
        "name: test",
        f"home: {{lat_deg: {HOME[0]}, lon_deg: {HOME[1]}, alt_m: {HOME[2]}}}",
        "floor: true",
        "obstacles:",
        *(f"  {line}" for line in lines),
    ])
    return World(parse_world_text(text + "\n", tmp_path / "test.yaml"))


def _fly(world: World, items: list[MissionItem], until=None, timeout_s: float = 120.0,
         target: str | None = None, sent: list[Setpoint] | None = None, **planning):
    """`target`: guidance.target, or None for the default; `planning`: planning keys."""
    base = default_config()
    if target is not None:
        base = dataclasses.replace(base, guidance=dataclasses.replace(base.guidance,
                                                                      target=target))
    if planning:
        base = dataclasses.replace(base, planning=dataclasses.replace(base.planning,
                                                                      **planning))
    config = scenario_config("smooth", base)
    f = make_flight(config=config, world=world)
    if sent is not None:
        send = f.companion.session.send_setpoint

        def recorded(sp, now) -> None:
            sent.append(sp)
            send(sp, now)

        f.companion.session.send_setpoint = recorded
    f.upload(items)
    f.start()
    if until is None:
        f.fly_to_end(timeout_s)
    else:
        f.harness.run_until(lambda: until(f), timeout_s)
    return f


def test_an_obstacle_that_appears_across_the_path_forces_a_replan_and_a_detour(tmp_path):
    # A wall across the straight line 9 m north: beyond the 5 m obstacle range at the start,
    # so the first path is straight, and the wall appears in the map on the way.
    world = _world("""
    - {type: box, center_ned: [9.0, 0.0, -1.5], size_m: [0.4, 4.0, 3.0], yaw_deg: 0}
    """, tmp_path)
    f = _fly(world, _items([(16.0, 0.0)], 2.0))
    log = f.log
    assert log.replans >= 1 and any(reason == "blocked" for _, _, reason in log.paths)
    first = log.paths[0][1]
    assert max(abs(p[1]) for p in first) < 0.5  # the first plan went straight
    track = airborne(f.sim.track)
    passing = [s for s in track if 8.0 < s.north_m < 10.0]
    # Round an end of the 4 m wall, or over its 3 m top, the airframe (0.3 m half width,
    # 0.15 m half height) clear of it.
    went_round = all(abs(s.east_m) > 2.0 + 0.3 for s in passing)
    went_over = all(-s.down_m > 3.0 + 0.15 for s in passing)
    assert passing and (went_round or went_over)
    seen = clearance(f.sim.track, world, airframe_half_m(default_config()))
    assert seen.min_m >= MARGIN_M
    assert "avoidd: mission finished" in f.texts() or f.sim.truth.landed


def test_velocity_targets_fly_the_detour_and_reach_the_waypoint(tmp_path):
    # The same wall appearing across the path, flown with guidance.target velocity: the
    # companion closes the position loop, over the link, and still flies round the wall.
    world = _world("""
    - {type: box, center_ned: [9.0, 0.0, -1.5], size_m: [0.4, 4.0, 3.0], yaw_deg: 0}
    """, tmp_path)
    sent: list[Setpoint] = []
    f = _fly(world, _items([(16.0, 0.0)], 2.0), target="velocity", sent=sent)
    # The path went as velocity targets with a yaw; position targets only held still.
    assert sum(sp.type_mask == MASK_VELOCITY_YAW for sp in sent) > len(sent) / 2
    assert all(sp.velocity_ned == (0.0, 0.0, 0.0) for sp in sent if sp.position_ned)
    log = f.log
    assert log.replans >= 1 and any(reason == "blocked" for _, _, reason in log.paths)
    assert "avoidd: item 2 reached" in f.texts(), f.texts()
    assert f.misses()[-1] < 0.5, f.misses()
    seen = clearance(f.sim.track, world, airframe_half_m(default_config()))
    assert not seen.collided and seen.min_m > 0.0
    assert "avoidd: mission finished" in f.texts() or f.sim.truth.landed


def test_an_unreachable_goal_holds_with_a_statustext_and_no_crash(tmp_path):
    # The goal sits inside a closed room. The planner may probe the parts of the room it has
    # not seen yet (unseen space far away is allowed), but whenever it finds no path the
    # vehicle holds and the pilot is told, and it never gets in.
    world = _world(CLOSED_ROOM, tmp_path)
    f = _fly(world, _items([(12.0, 0.0)], 2.0),
             until=lambda f: any("no path" in t for t in f.texts()), timeout_s=90)
    told = next(t for t, *_, text in f.gcs.statustexts if "no path" in text)
    assert any("no path" in t and "holding" in t for t in f.texts()), f.texts()
    # It holds facing the goal, so the camera looks at what stands in the way.
    hold = f.companion.sequencer.flight.last_setpoint
    north, east, _ = hold.position_ned
    assert hold.velocity_ned == (0.0, 0.0, 0.0)
    assert math.isclose(hold.yaw_rad, math.atan2(0.0 - east, 12.0 - north), abs_tol=0.01)
    f.harness.run_for(6.0)
    # Until a retry finds a path again (the room's far side may still be unseen), the
    # vehicle brakes: it never speeds up, and given the time it comes to a stop.
    again = min((t for t, _, _ in f.log.paths if t > told), default=math.inf)
    held = [s for s in f.sim.track if told <= s.t_s < again]
    speeds = [math.hypot(s.vn_m_s, s.ve_m_s) for s in held]
    assert held and max(speeds) <= speeds[0] + 0.2, speeds
    late = [v for sample, v in zip(held, speeds) if sample.t_s >= told + 2.5]
    assert again - told < 2.0 or (late and late[0] < 0.5), speeds
    track = airborne(f.sim.track)
    assert min(math.hypot(s.north_m - 12.0, s.east_m) for s in track) > 1.8  # never got in
    seen = clearance(f.sim.track, world, airframe_half_m(default_config()))
    assert seen.min_m >= MARGIN_M
    assert f.sim.truth.armed and not f.sim.truth.landed
    before = f.sim.truth.setpoints_received
    f.harness.run_for(1.0)
    assert f.sim.truth.setpoints_received > before  # still streaming: holding, not dead


CLOSED_ROOM = """
    - {type: box, center_ned: [10.0, 0.0, -2.0], size_m: [0.2, 4.2, 4.0], yaw_deg: 0}
    - {type: box, center_ned: [14.0, 0.0, -2.0], size_m: [0.2, 4.2, 4.0], yaw_deg: 0}
    - {type: box, center_ned: [12.0, 2.0, -2.0], size_m: [4.2, 0.2, 4.0], yaw_deg: 0}
    - {type: box, center_ned: [12.0, -2.0, -2.0], size_m: [4.2, 0.2, 4.0], yaw_deg: 0}
    - {type: box, center_ned: [12.0, 0.0, -4.1], size_m: [4.2, 4.2, 0.2], yaw_deg: 0}
    """


def test_a_leg_that_gets_no_closer_gives_up_holds_and_tells_the_pilot(tmp_path):
    # The closed room again: retrying and probing for a way in gets the vehicle no closer.
    # Once `no_progress_s` has passed so, it holds for good and the pilot hears it, once.
    world = _world(CLOSED_ROOM, tmp_path)
    f = _fly(world, _items([(12.0, 0.0)], 2.0), no_progress_s=8.0,
             until=lambda f: any("no way found" in t for t in f.texts()), timeout_s=90)
    told = next(t for t, *_, text in f.gcs.statustexts if "no way found" in text)
    assert "avoidd: no way found to item 2: holding" in f.texts()
    f.harness.run_for(15.0)
    assert sum("no way found" in t for t in f.texts()) == 1
    settled = [s for s in f.sim.track if s.t_s >= told + 3.0]
    assert settled and max(math.hypot(s.vn_m_s, s.ve_m_s) for s in settled) < 0.3
    spread = max(math.dist((a.north_m, a.east_m), (settled[0].north_m, settled[0].east_m))
                 for a in settled)
    assert spread < 0.5  # it stays where it gave up
    plans = [t for t, _, _ in f.log.paths if t > told + 0.5]
    assert not plans  # and plans no more
    seen = clearance(f.sim.track, world, airframe_half_m(default_config()))
    assert seen.min_m >= MARGIN_M
    assert f.sim.truth.armed and not f.sim.truth.landed
    # The suites end such a mission as unfinished soon after, not at their timeout.
    before = f.harness.now
    with pytest.raises(FlightError, match="did not end"):
        f.fly_to_end(60.0, pilot_after_s=2.0)
    assert f.harness.now - before < 3.0


def test_a_goal_inside_an_obstacle_is_repaired_to_free_space_next_to_it(tmp_path):
    world = _world("""
    - {type: cylinder, base_ned: [12.0, 0.0, 0.0], radius_m: 0.4, height_m: 4.0}
    """, tmp_path)
    f = _fly(world, _items([(12.0, 0.0)], 2.0))
    texts = f.texts()
    assert "avoidd: item 2 reached" in texts, texts
    track = airborne(f.sim.track)
    closest = min(math.hypot(s.north_m - 12.0, s.east_m) for s in track)
    assert 0.4 < closest < 0.4 + 1.5  # next to the column, within the repair radius
    seen = clearance(f.sim.track, world, airframe_half_m(default_config()))
    assert seen.min_m >= MARGIN_M
