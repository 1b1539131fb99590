"""A slow link (200 ms each way, as a loaded telemetry radio): frames still find their poses,
the speed is capped to what one round trip allows, and the obstacle across the path is
avoided. Before, every frame gave up on its pose and the vehicle hovered without a map;
flying at full speed instead went into the obstacle, a round trip late on every turn."""

from __future__ import annotations

import math

from test_avoidance_events import _items, _world

from avoidd.config import default_config
from avoidd.settings_from_config import airframe_half_m
from avoidd.sim.assessment import clearance
from avoidd.sim.harness import Pipe
from avoidd.sim.in_memory import make_flight
from avoidd.sim.options import SimOptions
from avoidd.sim.scenario import scenario_config

ACROSS = "- {type: box, center_ned: [8.0, 0.0, -1.0], size_m: [1.0, 3.0, 2.0], yaw_deg: 0}"
DELAY_S = 0.2


def test_a_slow_link_maps_caps_the_speed_and_avoids(tmp_path):
    config = scenario_config("smooth")
    f = make_flight(config=config, options=SimOptions(ekf_ready_s=2.0),
                    world=_world(ACROSS, tmp_path), up=Pipe(delay_s=DELAY_S),
                    down=Pipe(delay_s=DELAY_S))
    f.upload(_items([(16.0, 0.0)], 1.5))
    f.start()
    f.fly_to_end(150)
    assert f.misses()[-1] < 0.5
    assert clearance(f.sim.track, f.world, airframe_half_m(default_config())).min_m > 0.1
    stats = f.onboard.pipeline.stats
    assert stats.inserted > 0.8 * stats.frames, stats
    assert any("slow link" in t for t in f.texts()), f.texts()
    cap = config.guidance.latency_budget_m / (2 * DELAY_S)
    top = max(math.hypot(s.vn_m_s, s.ve_m_s) for s in f.sim.track)
    assert top <= 1.2 * cap, (top, cap)
