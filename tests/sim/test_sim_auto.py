"""AUTO: the vehicle flies its stored mission itself."""

from __future__ import annotations

import math

import numpy as np
from sim_testing import World, upload
from test_sim_mission_protocol import mission, wp

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.copter import CopterMode
from avoidd.mavlink.mission_items import MissionItem

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED


def _ready(**options) -> tuple[World, object]:
    world = World(ekf_ready_s=0.5, **options)
    gcs = world.link()
    world.run(1.0)
    return world, gcs


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    u = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + u * ab)))


def test_auto_flies_the_mission_in_straight_lines_and_lands_home() -> None:
    world, gcs = _ready()
    assert upload(gcs, mission()) == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.set_mode(CopterMode.GUIDED) == ACCEPTED
    assert gcs.arm() == ACCEPTED
    assert gcs.set_mode(CopterMode.AUTO) == ACCEPTED  # armed on the ground: takes off
    start = world.now
    assert world.run_until(lambda: not world.vehicle.truth.armed, 120.0)
    texts = gcs.texts()
    for seq in (1, 2, 4, 5):
        assert f"Reached command #{seq}" in texts
    assert "Mission: 1 Takeoff" in texts and "Mission: 5 RTL" in texts
    assert [m.seq for m in gcs.received("MISSION_ITEM_REACHED")] == [1, 2, 4, 5]
    tr = np.array([(s.t_s, s.north_m, s.east_m, s.down_m, s.vn_m_s, s.ve_m_s)
                   for s in world.vehicle.track if s.t_s >= start])
    # Legs: takeoff (0,0,0)->(0,0,-10), (0,0,-10)->(20,0,-10), (20,0,-10)->(20,20,-15) at
    # 3 m/s after DO_CHANGE_SPEED, then RTL: climb to 15 m (already), home, land.
    corners = np.array([[0, 0, 0], [0, 0, -10], [20, 0, -10], [20, 20, -15], [0, 0, -15],
                        [0, 0, 0]], dtype=float)
    worst = max(min(_segment_distance(p, corners[i], corners[i + 1]) for i in range(5))
                for p in tr[:, 1:4])
    assert worst < 0.15  # the track never leaves the straight legs
    assert np.hypot(tr[:, 1] - 20, tr[:, 2]).min() < 1.0  # WP 2 reached ...
    at_wp2 = tr[np.hypot(tr[:, 1] - 20, tr[:, 2]) < 0.2, 0]
    assert at_wp2.max() - at_wp2.min() >= 2.0  # ... and held for its param1 = 2 s
    leg3 = tr[(tr[:, 2] > 2) & (tr[:, 2] < 18) & (tr[:, 1] > 19)]
    assert np.hypot(leg3[:, 4], leg3[:, 5]).max() <= 3.0 + 0.05  # DO_CHANGE_SPEED 3 m/s
    final = world.vehicle.truth
    assert final.landed and math.hypot(final.north_m, final.east_m) < 0.1
    mc = gcs.wait_for("MISSION_CURRENT")
    assert mc.mission_state == mavlink.MISSION_STATE_COMPLETE


def test_auto_refused_on_the_ground_without_takeoff_item() -> None:
    world, gcs = _ready()
    items = mission()
    no_takeoff = [items[0], wp(1, 10, 0, 10)]
    upload(gcs, no_takeoff)
    gcs.set_mode(CopterMode.GUIDED)
    gcs.arm()
    assert gcs.set_mode(CopterMode.AUTO) == mavlink.MAV_RESULT_FAILED
    assert "Auto: Missing Takeoff Cmd" in gcs.texts()
    assert world.vehicle.truth.mode == CopterMode.GUIDED


def test_auto_from_the_air_starts_at_the_first_waypoint_and_lands() -> None:
    world, gcs = _ready()
    items = mission()
    land = MissionItem(seq=3, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                       command=mavlink.MAV_CMD_NAV_LAND)
    upload(gcs, [items[0], items[1], wp(2, -10, 10, 8), land])
    world.flying_guided(gcs, 8.0)
    assert gcs.set_mode(CopterMode.AUTO) == ACCEPTED
    assert world.run_until(lambda: not world.vehicle.truth.armed, 60.0)
    t = world.vehicle.truth
    assert math.dist((t.north_m, t.east_m), (-10, 10)) < 0.2  # landed where it was
    assert "Reached command #3" in gcs.texts()


def test_mission_set_current_jumps_in_flight() -> None:
    world, gcs = _ready()
    upload(gcs, [mission()[0], mission()[1], wp(2, 30, 0, 10), wp(3, 0, -30, 10)])
    world.flying_guided(gcs, 10.0)
    gcs.set_mode(CopterMode.AUTO)
    world.run(3.0)
    gcs.send(gcs.mav.mission_set_current_encode(1, 1, 3))
    world.run(20.0)
    t = world.vehicle.truth
    assert math.dist((t.north_m, t.east_m), (0, -30)) < 0.2
    assert "Reached command #2" not in gcs.texts()


def test_do_jump_repeats_legs() -> None:
    world, gcs = _ready()
    items = mission()
    jump = MissionItem(seq=4, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_JUMP,
                       param1=2, param2=1)  # back to seq 2, once
    rtl = MissionItem(seq=5, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                      command=mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    upload(gcs, [items[0], items[1], wp(2, 15, 0, 10), wp(3, 15, 15, 10), jump, rtl])
    gcs.set_mode(CopterMode.GUIDED)
    gcs.arm()
    gcs.set_mode(CopterMode.AUTO)
    assert world.run_until(lambda: not world.vehicle.truth.armed, 120.0)
    reached = [m.seq for m in gcs.received("MISSION_ITEM_REACHED")]
    assert reached == [1, 2, 3, 2, 3, 5]
