"""The reaction-time yardstick: from a mover coming into view to the first brake or replan,
only for movers that came close, and infinite when none came before the closest approach."""

from __future__ import annotations

import math

import numpy as np

from avoidd.sim.reaction import reaction_times_s, unseen_contacts
from avoidd.sim.track import TrackSample
from avoidd.sim.world import World
from avoidd.sim.world_file import parse_world_text

HOME = "home: {lat_deg: 45.0628, lon_deg: 7.659, alt_m: 240.0}"
FOV = (math.radians(43.5), math.radians(29.0))


def _world(path: str, speed: float) -> World:
    text = "\n".join([
        "name: test", HOME, "floor: true", "obstacles: []", "moving:",
        "  - name: person",
        "    shape: {type: box, size_m: [0.5, 0.5, 1.8]}",
        f"    path_ned: {path}",
        f"    speed_m_s: {speed}", ""])
    return World(parse_world_text(text, "test.yaml"))


def _track(duration_s: float = 6.0) -> list[TrackSample]:
    """Flying north at 2 m/s, 1.5 m up, facing north."""
    return [TrackSample(t, 2.0 * t, 0.0, -1.5, 2.0, 0.0, 0.0, 0.0, 4, True, False)
            for t in (k * 0.02 for k in range(int(duration_s / 0.02)))]


def test_a_crossing_person_counts_from_coming_into_view():
    # Walking west to east across north 8 m at 1 m/s, from 4 m west: the vehicle reaches
    # it at about 4 s; it comes within 5 m and the view well before.
    world = _world("[[8.0, -4.0, -0.9], [8.0, 4.0, -0.9]]", 1.0)
    events = [2.1, 3.0]
    out = reaction_times_s(_track(), world, events, 5.0, FOV, 0.3)
    assert len(out) == 1 and 0.0 < out[0] < 2.1
    # The same with no brake or replan before the closest approach: never.
    assert reaction_times_s(_track(), world, [5.9], 5.0, FOV, 0.3) == [math.inf]


def test_a_mover_that_stays_far_needs_no_reaction():
    world = _world("[[8.0, 6.0, -0.9], [8.0, 9.0, -0.9]]", 1.0)
    assert reaction_times_s(_track(), world, [], 5.0, FOV, 0.3) == []


def _clearance_of(world: World):
    half = np.array([0.3, 0.3, 0.15])
    return lambda s, name: world.mover_clearance(
        np.array([s.north_m, s.east_m, s.down_m]), half, s.yaw_rad, s.t_s, name)


def test_a_contact_counts_as_seen_only_if_the_camera_had_the_mover_in_view_before():
    # Met at north 8 m at 4 s, crossing from the west: in view for seconds before.
    ahead = _world("[[8.0, -4.0, -0.9], [8.0, 4.0, -0.9]]", 1.0)
    assert unseen_contacts(_track(), ahead, _clearance_of(ahead), 5.0, FOV) == (1, 0)
    # Overtaking it from behind at 3 m/s along the vehicle's line: it meets the vehicle
    # (north 2 t) from behind and was never in front of the camera.
    behind = _world("[[-4.0, 0.0, -0.9], [20.0, 0.0, -0.9]]", 3.0)
    assert unseen_contacts(_track(), behind, _clearance_of(behind), 5.0, FOV) == (0, 1)
    # One that never touches counts neither way.
    far = _world("[[8.0, 6.0, -0.9], [8.0, 9.0, -0.9]]", 1.0)
    assert unseen_contacts(_track(), far, _clearance_of(far), 5.0, FOV) == (0, 0)
