"""Poses reach perception stamped on our clock, so they line up with the true track."""

from __future__ import annotations

import math

import numpy as np

from avoidd.perception.pose_ring import PoseSample
from avoidd.sim.in_memory import make_flight


class _ListSink:
    def __init__(self) -> None:
        self.samples: list[PoseSample] = []
        self.autopilot_offset_s: float | None = None

    def write(self, sample: PoseSample) -> None:
        self.samples.append(sample)


def test_poses_are_stamped_with_the_autopilot_time_mapped_to_ours(demo_items):
    f = make_flight()
    sink = _ListSink()
    f.companion.poses = sink
    f.upload(demo_items)
    f.start()
    f.harness.run_for(20.0)
    assert len(sink.samples) > 20 * 25  # the 30 Hz pose stream, one sample per message
    # The harness runs both sides on one clock started together, so the offset is ~0.
    assert sink.autopilot_offset_s is not None and abs(sink.autopilot_offset_s) < 0.02
    t = np.array([s.t_s for s in f.sim.track])
    truth = [np.array([getattr(s, k) for s in f.sim.track]) for k in ("north_m", "east_m",
                                                                       "down_m")]
    errors = [math.dist(p.position_ned, [np.interp(p.t_s, t, axis) for axis in truth])
              for p in sink.samples]
    assert max(errors) < 0.05  # at 4 m/s a 10 ms stamping error would already show 4 cm
    assert all(b.t_s > a.t_s for a, b in zip(sink.samples, sink.samples[1:]))
