import math

import numpy as np
import pytest

from avoidd.geometry import Pose, euler_from_rotation, rotation_from_euler
from avoidd.sensing.pose_history import PoseHistory
from avoidd.sensing.quaternion import quaternion_from_rotation, rotation_from_quaternion, slerp


def _pose(x, yaw_deg, roll_deg=0.0, pitch_deg=0.0):
    return Pose.from_euler((x, 0.0, -2.0), math.radians(roll_deg), math.radians(pitch_deg),
                           math.radians(yaw_deg))


@pytest.mark.parametrize("angles", [(0, 0, 0), (10, -20, 170), (0, 0, 180), (180, 0, 0),
                                    (0, 89, 0), (-179, 45, -90), (0, 0, -179.9)])
def test_quaternion_round_trip(angles):
    r = rotation_from_euler(*np.radians(angles))
    q = quaternion_from_rotation(r)
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] >= 0
    assert np.allclose(rotation_from_quaternion(q), r, atol=1e-12)


def test_slerp_takes_the_short_way_across_180():
    q0 = quaternion_from_rotation(rotation_from_euler(0, 0, math.radians(170)))
    q1 = quaternion_from_rotation(rotation_from_euler(0, 0, math.radians(-170)))
    mid = rotation_from_quaternion(slerp(q0, q1, 0.5))
    assert abs(abs(math.degrees(euler_from_rotation(mid)[2])) - 180.0) < 1e-9


def test_midpoint_of_a_yaw_turn_gives_the_middle_yaw():
    history = PoseHistory()
    history.add(10.0, _pose(0.0, 10.0))
    history.add(10.04, _pose(0.4, 50.0))
    pose = history.at(10.02)
    assert pose is not None
    assert math.degrees(euler_from_rotation(pose.rotation)[2]) == pytest.approx(30.0)
    assert pose.translation == pytest.approx([0.2, 0.0, -2.0])
    quarter = history.at(10.01)
    assert math.degrees(euler_from_rotation(quarter.rotation)[2]) == pytest.approx(20.0)


def test_interpolates_a_combined_attitude_on_the_great_circle():
    history = PoseHistory()
    a, b = _pose(0, 0, 0, 0), _pose(0, 40, 20, 10)
    history.add(0.0, a)
    history.add(0.02, b)
    mid = history.at(0.01).rotation
    # Half-way: the same rotation takes a to mid and mid to b.
    assert np.allclose(mid @ a.rotation.T, b.rotation @ mid.T, atol=1e-12)


def test_frames_too_old_or_in_the_future_are_refused():
    history = PoseHistory(max_age_s=1.0)
    for i in range(21):
        history.add(i * 0.1, _pose(i * 0.1, 0.0))
    assert history.at(2.0 + 0.001) is None  # newer than the newest pose
    assert history.at(0.95) is None  # pruned: older than max_age
    assert history.at(1.5) is not None
    assert history.newest_s == pytest.approx(2.0)


def test_gap_or_distance_beyond_tolerance_is_refused():
    history = PoseHistory()
    history.add(0.0, _pose(0, 0))
    history.add(0.2, _pose(1, 0))  # a 200 ms hole in the pose stream
    assert history.at(0.1, tolerance_s=0.05) is None
    assert history.at(0.1, tolerance_s=0.1) is not None
    assert history.at(0.0) is not None and history.at(0.2) is not None


def test_out_of_order_adds_are_inserted_and_stale_ones_rejected():
    history = PoseHistory(max_age_s=1.0)
    history.add(1.0, _pose(1.0, 0))
    history.add(0.9, _pose(0.9, 0))  # late but within the window
    assert history.at(0.95).translation[0] == pytest.approx(0.95)
    assert not history.add(-0.5, _pose(0, 0))
    assert not history.add(math.nan, _pose(0, 0))
    assert history.rejected == 2
    history.add(1.0, _pose(5.0, 0))  # same time: replaces
    assert history.at(1.0).translation[0] == 5.0
    assert len(history) == 2


def test_empty_history_gives_none():
    assert PoseHistory().at(0.0) is None
    assert PoseHistory().newest_s is None
