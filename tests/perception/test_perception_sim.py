"""Perception in the simulated world: the D435 model renders, the real pipeline maps."""

from __future__ import annotations

import numpy as np
import pytest
from perception_rig import FRAME_S, Rig, world_from_yaml

from avoidd.geometry import camera_mount
from avoidd.mapping.occupancy import Occupancy
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.frame import DepthFrame

WALL = """
name: wall
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: false
obstacles:
  - {type: box, center_ned: [3.1, 0.0, -1.5], size_m: [0.2, 8.0, 4.0], yaw_deg: 0}
"""
HOVER = (0.0, 0.0, -1.5)


def _hover(rig: Rig, frames: int = 15, yaw: float = 0.0, expect: str = "inserted") -> None:
    for i in range(frames):
        assert rig.frame(i * FRAME_S, HOVER, yaw).status == expect


def test_wall_3m_ahead_is_occupied_at_3m_with_free_space_before_it(tmp_path):
    rig = Rig(world_from_yaml(WALL, tmp_path))
    _hover(rig)
    occupied = rig.pipeline.map.occupied_centres()
    assert len(occupied) > 500
    in_view = occupied[np.abs(occupied[:, 1]) < 1.5]
    assert np.all(np.abs(in_view[:, 0] - 3.0) <= 0.1 + 1e-9), np.unique(in_view[:, 0])
    assert occupied[:, 0].max() <= 3.1 + 1e-9  # nothing behind the wall's face
    m = rig.pipeline.map
    for north in np.arange(0.6, 2.8, 0.2):
        assert m.state_at(np.array([north, 0.0, -1.5])) == Occupancy.FREE, north
    assert m.state_at(np.array([3.6, 0.0, -1.5])) == Occupancy.UNKNOWN  # never seen


def test_airframe_is_not_in_the_map(tmp_path):
    rig = Rig(world_from_yaml(WALL, tmp_path))
    _hover(rig)
    m = rig.pipeline.map
    assert m.state_of_box(np.array(HOVER), np.array([0.4, 0.4, 0.25])) != Occupancy.OCCUPIED
    occupied = m.occupied_centres()
    assert np.min(np.linalg.norm(occupied - np.array(HOVER), axis=1)) > 2.5


def test_camera_mounted_90_degrees_right_puts_the_wall_on_the_right(tmp_path):
    east_wall = WALL.replace("[3.1, 0.0, -1.5], size_m: [0.2, 8.0, 4.0]",
                             "[0.0, 3.1, -1.5], size_m: [8.0, 0.2, 4.0]")
    rig = Rig(world_from_yaml(east_wall, tmp_path), mount=camera_mount((0.0, 0.1, 0.0),
                                                                       yaw_deg=90.0))
    _hover(rig)
    occupied = rig.pipeline.map.occupied_centres()
    assert len(occupied) > 500
    assert np.all(np.abs(occupied[:, 1] - 3.0) <= 0.1 + 1e-9)  # east, 3 m
    # The same camera facing right sees nothing of a 3 m wide wall straight ahead.
    narrow = WALL.replace("size_m: [0.2, 8.0, 4.0]", "size_m: [0.2, 3.0, 4.0]")
    ahead = Rig(world_from_yaml(narrow, tmp_path), mount=camera_mount((0.0, 0.1, 0.0),
                                                                      yaw_deg=90.0))
    _hover(ahead, expect="empty")
    assert len(ahead.pipeline.map.occupied_centres()) == 0


def test_a_walking_person_leaves_no_trail_while_the_wall_stays(tmp_path):
    world = world_from_yaml("""
        name: crossing
        home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
        floor: false
        obstacles:
          - {type: box, center_ned: [4.6, 0.0, -1.5], size_m: [0.2, 12.0, 4.0], yaw_deg: 0}
        moving:
          - {name: person, shape: {type: box, size_m: [0.5, 0.5, 1.8]},
             path_ned: [[2.5, -6.0, -1.5], [2.5, 6.0, -1.5]], speed_m_s: 1.2}
        """, tmp_path)
    rig = Rig(world)
    m = rig.pipeline.map
    person_band = []
    t = 0.0
    while t < 9.0:  # the person walks -6 -> +4.8 m east, crossing the view at 1.2 m/s
        rig.frame(t, HOVER)
        person_e = world.moving_positions(t)["person"][1]
        occupied = m.occupied_centres()
        band = occupied[(occupied[:, 0] > 1.9) & (occupied[:, 0] < 3.1)]
        # Every occupied voxel in the person's band that the camera sees through (not on the
        # last few degrees of the 80-degree field of view, where few rays cross it) is where
        # the person was within the last second.
        in_view = np.abs(np.degrees(np.arctan2(band[:, 1], band[:, 0]))) < 35.0
        stale = band[in_view & (np.abs(band[:, 1] - person_e) > 0.25 + 1.2 * 1.0 + 0.1)]
        assert len(stale) == 0, (t, person_e, stale[:5])
        person_band.append(int(np.count_nonzero(in_view)))
        wall = occupied[np.abs(occupied[:, 0] - 4.5) <= 0.1 + 1e-9]
        assert len(wall) > 100  # the wall behind is mapped and stays
        t += FRAME_S
    assert max(person_band) > 20  # the person was mapped while in view
    assert person_band[-1] == 0  # and is gone from the view once walked out of it


@pytest.mark.parametrize("value", [0, 65535])
def test_all_zero_and_all_max_frames_are_counted_not_fatal(tmp_path, value):
    rig = Rig(world_from_yaml(WALL, tmp_path), noise=False)
    from avoidd.perception.pose_ring import PoseSample
    from avoidd.sensing.frame import DepthFrame

    for t in (0.0, 0.1):
        rig.pipeline.add_pose(PoseSample(t, HOVER, 0.0, 0.0, 0.0))
    depth = np.full((480, 640), value, dtype=np.uint16)
    outcome = rig.pipeline.process(DepthFrame.checked(depth, rig.intrinsics, 0.05, 1))
    assert outcome.status == "empty"
    assert rig.pipeline.stats.empty == 1
    assert len(rig.pipeline.map.occupied_centres()) == 0


def test_a_frame_with_no_pose_is_dropped_and_counted(tmp_path):
    rig = Rig(world_from_yaml(WALL, tmp_path))
    _hover(rig, frames=3)
    stale = DepthFrame.checked(np.zeros((480, 640), np.uint16), rig.intrinsics, 60.0, 99)
    assert rig.pipeline.process(stale).status == "no_pose"
    assert rig.pipeline.stats.dropped_no_pose == 1


def test_open_space_beyond_the_obstacle_range_is_seen_free_not_occupied(tmp_path):
    far_wall = WALL.replace("[3.1, 0.0, -1.5]", "[8.1, 0.0, -1.5]")
    rig = Rig(world_from_yaml(far_wall, tmp_path))
    _hover(rig)
    m = rig.pipeline.map
    assert len(m.occupied_centres()) == 0  # 8 m is beyond the 5 m obstacle range
    for north in np.arange(0.6, 4.6, 0.4):
        assert m.state_at(np.array([north, 0.0, -1.5])) == Occupancy.FREE, north
    assert m.state_at(np.array([5.6, 0.0, -1.5])) == Occupancy.UNKNOWN  # past map range


def test_a_pose_of_a_new_epoch_starts_a_new_map(tmp_path):
    """After a jump of the estimate, what was mapped is in the old frame: it goes, and a
    frame older than the jump finds no pose to be placed with."""
    rig = Rig(world_from_yaml(WALL, tmp_path), noise=False)
    assert rig.frame(1.0, HOVER).status == "inserted"
    assert len(rig.pipeline.map.occupied_centres()) > 0
    rig.pipeline.add_pose(PoseSample(1.2, (0.0, 2.0, -1.5), 0.0, 0.0, 0.0, epoch=1))
    assert len(rig.pipeline.map.occupied_centres()) == 0
    assert rig.pipeline.stats.map_resets == 1
    stale = DepthFrame.checked(np.zeros((480, 640), np.uint16), rig.intrinsics, 1.1, 99)
    assert rig.pipeline.process(stale).status == "no_pose"
