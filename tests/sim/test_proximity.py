"""Simple avoidance in the simulated Copter, fed by OBSTACLE_DISTANCE: it stops velocity
targets short of a wall, only when enabled, forgets stale messages, turns obstacles with the
heading, and (as ArduPilot) leaves position targets alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_testing import POS_VEL, VELOCITY_ONLY, World

from avoidd.mavlink.codec import Codec
from avoidd.mavlink.obstacle_distance import obstacle_distance_message
from avoidd.sim.options import SimOptions, SimOptionsError
from avoidd.sim.proximity import Proximity, limit_velocity

WITH_YAW = VELOCITY_ONLY & ~0x400  # MAVLink: type_mask bit 10 clear = use yaw
MIN_CM, MAX_CM = 35, 500
FOV_DEG = 40.0
MARGIN_M = 0.7
TOLERANCE_M = 0.1


def wall_sectors(north: float, east: float, yaw_rad: float, normal: tuple[float, float],
                 offset_m: float) -> list[int]:
    """What a forward camera (+-40 deg) sees of the wall {p : normal . p = offset} (NE)."""
    out = []
    for j in range(72):
        rel = (j * 5 + 180) % 360 - 180
        if abs(rel) > FOV_DEG:
            out.append(65535)
            continue
        bearing = yaw_rad + math.radians(rel)
        toward = normal[0] * math.cos(bearing) + normal[1] * math.sin(bearing)
        gap = offset_m - (normal[0] * north + normal[1] * east)
        d = gap / toward if toward > 1e-6 else math.inf
        out.append(max(MIN_CM, int(d * 100)) if 0 < d * 100 <= MAX_CM else MAX_CM + 1)
    return out


def message(sectors: list[int], t: float):
    """Through the codec and back, as the vehicle would receive it."""
    codec = Codec(1, 196)
    return codec.decode(codec.encode(obstacle_distance_message(sectors, MIN_CM, MAX_CM,
                                                               int(t * 1e6))))[0]


def fly_at_wall(type_mask: int = VELOCITY_ONLY, seconds: float = 15.0, stop_stream_s=None,
                yaw_deg: float = 0.0, **options) -> World:
    """Take off, then fly at 3 m/s along the heading toward a wall 10 m away, streaming
    what the camera sees of it at 10 Hz."""
    world = World(ekf_ready_s=0.5, **options)
    gcs, companion = world.link(), world.link(1, 196)
    world.flying_guided(gcs, 5.0)
    yaw = math.radians(yaw_deg)
    normal = (math.cos(yaw), math.sin(yaw))
    vel = (3.0 * normal[0], 3.0 * normal[1], 0.0)
    start = world.now
    while world.now - start < seconds:
        t = world.vehicle.truth
        if type_mask == VELOCITY_ONLY:
            gcs.setpoint(WITH_YAW, vel=vel, yaw=yaw)
        else:  # a target moving at 3 m/s, at most 2 m ahead, as avoidd's guidance streams
            along = min(3.0 * (world.now - start), t.north_m * normal[0] + t.east_m * normal[1]
                        + 2.0)
            gcs.setpoint(type_mask, pos=(along * normal[0], along * normal[1], -5.0), vel=vel)
        if stop_stream_s is None or world.now - start < stop_stream_s:
            sectors = wall_sectors(t.north_m, t.east_m, t.yaw_rad, normal, 10.0)
            companion.send(obstacle_distance_message(sectors, MIN_CM, MAX_CM,
                                                     int(world.now * 1e6)))
        world.run(0.1)
    return world


def furthest_along(world: World, yaw_deg: float = 0.0) -> float:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return max(p.north_m * c + p.east_m * s for p in world.vehicle.track)


# --- the boundary ---------------------------------------------------------------------------


def test_a_wall_ahead_becomes_an_obstacle_ahead() -> None:
    prox = Proximity(MARGIN_M, 0.0, 1.0, 3.0)
    prox.handle(message(wall_sectors(0.0, 0.0, 0.0, (1.0, 0.0), 2.0), 0.0), 0.0)
    assert prox.valid.tolist() == [True, True, False, False, False, False, False, True]
    obstacles = prox.obstacles_body(0.0)
    nearest = obstacles[np.argmin(np.hypot(obstacles[:, 0], obstacles[:, 1]))]
    # The front face's segment, from -22.5 to +22.5 deg at 2 m, is nearest straight ahead.
    assert nearest == pytest.approx([2.0 * math.cos(math.radians(22.5)), 0.0], abs=1e-6)


def test_readings_ardupilot_ignores_leave_a_face_empty() -> None:
    prox = Proximity(MARGIN_M, 0.0, 1.0, 3.0)
    for bad in (0, 65535, MIN_CM - 1, MAX_CM + 1):
        prox.handle(message([bad] * 72, 0.0), 0.0)
        assert not prox.valid.any(), bad
    msg = message([200] * 72, 0.0)
    msg.increment_f, msg.increment = 0.0, 0
    prox.handle(msg, 0.0)  # no sector width: dropped
    assert not prox.valid.any()


def test_messages_expire_after_half_a_second() -> None:
    prox = Proximity(MARGIN_M, 0.0, 1.0, 3.0)
    prox.handle(message([150] * 72, 10.0), 10.0)
    assert prox.limiter(0.0, 10.5) is not None
    assert prox.limiter(0.0, 10.51) is None
    assert len(prox.obstacles_body(10.51)) == 0


def test_obstacles_turn_with_the_heading() -> None:
    prox = Proximity(MARGIN_M, 0.0, 1.0, 3.0)
    prox.handle(message(wall_sectors(0.0, 0.0, 0.0, (1.0, 0.0), 1.2), 0.0), 0.0)
    east = prox.limiter(math.pi / 2, 0.0)  # the vehicle now faces east: so does the wall
    assert east is not None
    assert east(np.array([0.0, 2.0, 0.0]))[1] < 0.5  # toward it
    assert east(np.array([0.0, -2.0, 0.0])) == pytest.approx([0.0, -2.0, 0.0])  # away
    north = prox.limiter(0.0, 0.0)
    assert north(np.array([2.0, 0.0, 0.0]))[0] < 0.5
    assert north(np.array([-2.0, 0.0, 0.0])) == pytest.approx([-2.0, 0.0, 0.0])


def test_velocity_is_cut_only_toward_the_obstacle() -> None:
    wall = np.array([[2.0, 0.0]])  # 2 m north
    slid = limit_velocity(np.array([3.0, 2.0, 0.0]), wall, 0.7, 1.0, 1.0)
    assert slid[0] == pytest.approx(math.sqrt(2 * (1.3 - 0.5)))  # sqrt controller, 1 m/s^2
    assert slid[1:] == pytest.approx([2.0, 0.0])  # sideways kept: slide
    assert limit_velocity(np.array([-3.0, 0.0, 0.0]), wall, 0.7, 1.0, 1.0)[0] == -3.0


# --- flying -----------------------------------------------------------------------------------


def test_velocity_targets_stop_the_margin_short_of_a_wall() -> None:
    world = fly_at_wall(avoid_enable=True, avoid_margin_m=MARGIN_M, proximity_filter_hz=0.0)
    assert furthest_along(world) <= 10.0 - MARGIN_M + TOLERANCE_M
    assert furthest_along(world) > 10.0 - MARGIN_M - 0.5  # stopped near it, not far away
    assert math.hypot(world.vehicle.truth.vn_m_s, world.vehicle.truth.ve_m_s) < 0.05


def test_the_stop_turns_with_the_vehicle() -> None:
    world = fly_at_wall(yaw_deg=90.0, avoid_enable=True, avoid_margin_m=MARGIN_M,
                        proximity_filter_hz=1.0)
    assert 10.0 - MARGIN_M - 0.5 < furthest_along(world, 90.0) <= 10.0 - MARGIN_M + TOLERANCE_M


def test_without_avoidance_the_vehicle_flies_through() -> None:
    assert furthest_along(fly_at_wall(avoid_enable=False)) > 30.0


def test_a_stream_that_stops_stops_protecting() -> None:
    world = fly_at_wall(stop_stream_s=6.0, seconds=12.0, avoid_enable=True,
                        avoid_margin_m=MARGIN_M, proximity_filter_hz=0.0)
    assert furthest_along(world) > 12.0


def test_position_targets_are_not_limited_as_in_ardupilot() -> None:
    world = fly_at_wall(POS_VEL, avoid_enable=True, avoid_margin_m=MARGIN_M,
                        proximity_filter_hz=0.0)
    assert furthest_along(world) > 30.0
    what_if = fly_at_wall(POS_VEL, avoid_enable=True, avoid_margin_m=MARGIN_M,
                          proximity_filter_hz=0.0, avoid_position_targets=True)
    assert furthest_along(what_if) <= 10.0 - MARGIN_M + TOLERANCE_M


def test_the_default_proximity_filter_lags_too_much_to_stop_at_3_m_s() -> None:
    # PRX_FILT's default 0.25 Hz: why the README asks for 0 (or at least 1 Hz).
    assert furthest_along(fly_at_wall(avoid_enable=True, avoid_margin_m=MARGIN_M)) > 10.0


def test_avoidance_options_are_validated() -> None:
    for field in ("avoid_margin_m", "proximity_filter_hz"):
        with pytest.raises(SimOptionsError, match=field):
            SimOptions(**{field: -0.1})
    assert SimOptions().avoid_enable is False
