"""The simulator's perception (avoidd.sim.onboard) drives the perception process's core:
reports on its grid of report periods, and a starved CPU modelled around it, not in it."""

from __future__ import annotations

import numpy as np
import pytest
from test_avoidance_events import _world

from avoidd.perception.core import IDLE_POLL_S
from avoidd.sim.in_memory import Flight, make_flight

OBSTACLES = "- {type: box, center_ned: [4.0, 0.0, -1.0], size_m: [1.0, 1.0, 2.0], yaw_deg: 0}"


def _recorded(tmp_path) -> tuple[Flight, list[float], list[float]]:
    """A flight on the ground with the camera on board; the times frames are read and
    maps handed to planning, from now on."""
    f = make_flight(world=_world(OBSTACLES, tmp_path))
    onboard = f.onboard
    assert onboard is not None
    reads: list[float] = []
    maps: list[float] = []
    add_frame, submit_map = onboard.core.add_frame, onboard.planning.submit_map

    def read(frame, now):
        reads.append(now)
        return add_frame(frame, now)

    def hand_on(export, now):
        maps.append(now)
        submit_map(export, now)

    onboard.core.add_frame = read
    onboard.planning.submit_map = hand_on
    return f, reads, maps


def test_maps_go_to_planning_every_report_period_as_from_the_worker(tmp_path):
    """Every period, whether frames could be mapped or not (no pose before the EKF is
    ready, 2 s in): the report carries the statistics the daemon warns from. As in the
    worker, the core is polled on each frame and after IDLE_POLL_S without one, so a
    report goes out at the first poll on or after its time on the grid."""
    f, reads, maps = _recorded(tmp_path)
    f.harness.run_for(4.0)
    assert 55 <= len(reads) <= 61  # 15 fps, on the steps of 10 ms
    steps = f.onboard.core.report_period_s * np.arange(len(maps))
    late = np.asarray(maps) - steps
    late -= late.min()  # behind the grid of report periods they keep
    assert np.all(late < IDLE_POLL_S + 1e-6)
    assert 39 <= len(maps) <= 41
    polled = set(np.round(reads, 6)) | {round(r + IDLE_POLL_S, 6) for r in reads}
    assert all(round(m, 6) in polled for m in maps)
    stats = f.onboard.pipeline.stats
    assert stats.dropped_no_pose > 10 and stats.inserted > 10
    assert f.onboard.map_t_s == maps[-1]


@pytest.mark.parametrize(("every", "late_s"), [(5, 0.2), (3, 0.0)])
def test_a_starved_worker_reads_every_nth_frame_and_reports_only_when_its_loop_ends(
        tmp_path, every, late_s):
    f, reads, maps = _recorded(tmp_path)
    f.onboard.starve_every, f.onboard.starve_late_s = every, late_s
    f.harness.run_for(3.0)
    frame_period = f.onboard.frame_period_s
    gaps = np.diff(reads)
    assert np.all(gaps > (every - 1) * frame_period) and np.all(gaps < (every + 1) * frame_period)
    ends = [t + late_s for t in reads]
    # A map goes out when a read frame's loop ends, never between (the worker is busy).
    assert all(min(abs(m - e) for e in ends) < 0.011 for m in maps)
    assert len(maps) >= len(reads) - 1
