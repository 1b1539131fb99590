"""PerceptionCore, the rules the perception process and the in-memory simulator share: poses
and frames in with their times, reports and the camera's health out."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pytest
from synthetic_depth import D435_640, Rect, render_depth

from avoidd.config import default_config
from avoidd.perception.core import PerceptionCore
from avoidd.perception.pose_ring import PoseSample
from avoidd.sensing.frame import DepthFrame

WALL_M = {"a": 3.0, "b": 3.5}  # two looks: the same look twice is a repeated image


@functools.cache
def _depth(look: str) -> np.ndarray:
    wall = Rect((0.0, 0.0, WALL_M[look]), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 8.0, 6.0)
    depth = np.round(render_depth([wall], D435_640) / D435_640.depth_scale_m)
    return depth.astype(np.uint16)


@dataclass(frozen=True)
class Pose_:
    t_s: float


@dataclass(frozen=True)
class Frame:
    t_s: float  # stamped and arriving then
    look: str = "a"


@dataclass(frozen=True)
class Poll:
    now: float
    report: bool  # a report comes out
    mapped: int = 0  # frames inserted so far
    no_pose: int = 0  # frames dropped for want of a pose so far


R, _ = True, False

CASES = [
    ("no frames: a report every period from the first poll",
     [Poll(0.0, R), Poll(0.05, _), Poll(0.1, R), Poll(0.15, _), Poll(0.2, R)], None, None),
    ("a frame waits for its pose and is mapped when the pose comes",
     [Pose_(0.97), Frame(1.0), Poll(1.0, R, 0), Pose_(1.03), Poll(1.04, _, 1)], 1.0, None),
    ("a frame whose pose never comes is dropped after pose_wait_s, not guessed",
     [Frame(1.0), Poll(1.0, R), Poll(1.4, R), Poll(1.45, _), Poll(1.6, R, 0, 1)], 1.0, None),
    ("two frames caught up together: only the newer is mapped",
     [Frame(1.0), Frame(1.05, "b"), Pose_(0.98), Pose_(1.02), Pose_(1.06), Poll(1.1, R, 1)],
     1.05, None),
    ("the same image again and again: frozen since it first came",
     [Pose_(1.0), Frame(1.0), Poll(1.0, R, 1), Pose_(1.1), Frame(1.1), Poll(1.1, R, 2),
      Pose_(1.2), Frame(1.2), Poll(1.2, R, 3)], 1.2, 1.0),
    ("a changed image ends the freeze",
     [Pose_(1.0), Frame(1.0), Pose_(1.1), Frame(1.1), Pose_(1.2), Frame(1.2, "b"),
      Poll(1.2, R, 1)], 1.2, None),
    ("jittering polls keep the grid of report periods",
     [Poll(0.0, R), Poll(0.13, R), Poll(0.19, _), Poll(0.2, R), Poll(0.31, R), Poll(0.39, _),
      Poll(0.4, R)], None, None),
    ("a poll a period late gets one report, not a burst: the grid restarts",
     [Poll(0.0, R), Poll(0.35, R), Poll(0.36, _), Poll(0.44, _), Poll(0.45, R)], None, None),
]


@pytest.mark.parametrize(("events", "frame_t_s", "frozen_since_s"),
                         [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_core_maps_reports_and_judges_frames_by_the_times_given(
        events: list, frame_t_s: float | None, frozen_since_s: float | None) -> None:
    core = PerceptionCore.from_config(default_config())
    assert core.report_period_s == pytest.approx(0.1)
    seen: list[tuple] = []
    wanted: list[tuple] = []
    for i, event in enumerate(events):
        if isinstance(event, Pose_):
            core.add_pose(PoseSample(event.t_s, (0.0, 0.0, -1.5), 0.0, 0.0, 0.0))
        elif isinstance(event, Frame):
            frame = DepthFrame.checked(_depth(event.look), D435_640, event.t_s, i)
            core.add_frame(frame, event.t_s)
        else:
            report = core.poll(event.now)
            st = core.pipeline.stats
            seen.append((event.now, report is not None, st.inserted, st.dropped_no_pose))
            wanted.append((event.now, event.report, event.mapped, event.no_pose))
            if report is not None:
                assert (report.t_s, report.map.t_s, core.map_t_s) == (event.now,) * 3
                assert report.stats["inserted"] == st.inserted
                assert (report.frame_t_s, report.frozen_since_s) == \
                    (core.frame_t_s, core.frozen_since_s)
    assert seen == wanted
    assert (core.frame_t_s, core.frozen_since_s) == (frame_t_s, frozen_since_s)


def test_a_frame_s_health_and_sectors_come_back_before_it_is_mapped() -> None:
    """The backstop and the health check must not wait for the map's insert."""
    core = PerceptionCore.from_config(default_config())
    core.add_pose(PoseSample(1.0, (0.0, 0.0, -1.5), 0.0, 0.0, 0.0))
    news = core.add_frame(DepthFrame.checked(_depth("a"), D435_640, 1.0, 1), 1.0)
    assert news.frame_t_s == 1.0 and news.frozen_since_s is None
    assert news.sectors is not None and news.sectors.levelled
    assert int(news.sectors.distances_cm.min()) < 400  # the wall, 3 m ahead
    assert core.pipeline.stats.frames == 0  # not placed yet
    report = core.poll(1.0)
    assert report is not None and report.sectors is news.sectors
    assert core.pipeline.stats.inserted == 1 and report.map.num_leaves > 0


def test_without_a_backstop_no_sectors_are_made() -> None:
    core = PerceptionCore.from_config(default_config(), backstop=False)
    news = core.add_frame(DepthFrame.checked(_depth("a"), D435_640, 1.0, 1), 1.0)
    assert news.sectors is None
    report = core.poll(1.0)
    assert report is not None and report.sectors is None


def test_a_report_period_that_is_not_positive_is_refused() -> None:
    core = PerceptionCore.from_config(default_config())
    with pytest.raises(ValueError, match="report period"):
        PerceptionCore(core.pipeline, 0.5, 0.0)
