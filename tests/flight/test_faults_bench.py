"""The fault suite's own functions on three cheap faults (bench/faults.py runs them all): a
frozen camera must end in a hold within the stopping distance, a link losing 30 % of its
messages must still be flown through, and so must a CPU starved of time, slower, none of
them touching anything. Also the simulator's
fault hooks the suite injects with: a faulty link, a dying planner, a GPS glitch."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

from avoidd.config import default_config
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.settings_from_config import make_replanner
from avoidd.sim.estimator import PositionEstimator
from avoidd.sim.harness import Pipe
from avoidd.sim.planning_pump import SimulatedPlanning

BENCH = Path(__file__).resolve().parents[2] / "bench" / "faults.py"


def _bench():
    spec = importlib.util.spec_from_file_location("faults_bench", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


faults = _bench()


def _survived(run) -> None:
    assert not run.collided, run.min_clearance_m
    assert not run.flyaway, (run.max_deviation_m, run.travel_m, run.stop_bound_m)
    assert run.time_to_safe_s is not None and math.isfinite(run.time_to_safe_s), run.safe_by
    assert run.finished, run.error
    summary = faults.summary([run], run.wall_s)
    assert {"faults", "collisions", "flyaways", "worst_time_to_safe_s"} <= summary.keys()
    assert summary["collisions"] == summary["flyaways"] == 0


def test_a_frozen_camera_holds_short_of_the_stopping_distance_then_flies_on():
    run = faults.fly(faults.BY_NAME["camera_freeze_2s"])
    _survived(run)
    assert run.safe_by == "rest" and run.time_to_safe_s < 2.0
    assert run.travel_m <= run.stop_bound_m
    assert "camera frozen" in run.notes


def test_a_link_losing_30_percent_is_flown_through():
    run = faults.fly(faults.BY_NAME["packet_loss_30"])
    _survived(run)
    assert run.safe_by == "flown"
    assert "dropped" in run.notes


def test_a_starved_cpu_flies_the_mission_slower_instead_of_holding():
    run = faults.fly(faults.BY_NAME["cpu_starved"])
    _survived(run)
    assert run.safe_by == "flown"  # never held in the air
    assert "verdicts" not in run.notes and "speed capped on slow maps" in run.notes
    cruise = faults.scenario_config("smooth").guidance.cruise_speed_m_s
    assert 1.0 < run.top_speed_m_s < cruise


def _heartbeats(n: int) -> list[bytes]:
    codec = Codec(1, 1)
    return [codec.encode(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)) for _ in range(n)]


def test_a_pipe_delays_duplicates_and_corrupts():
    frame = _heartbeats(1)[0]
    late = Pipe(delay_s=0.2)
    assert late.carry(frame, 1.0) == b"" and late.carry(b"", 1.1) == b""
    assert late.carry(b"", 1.2) == frame
    assert Pipe(duplicate=1.0).carry(frame) == frame + frame
    frames = _heartbeats(50)
    bad = Pipe(corrupt=1.0)
    receiver = Codec(2, 1)
    assert receiver.decode(bad.carry(b"".join(frames))) == []
    assert bad.corrupted == 50 and receiver.bad_frames > 0


def test_inline_planning_dies_and_restarts_as_the_planner_process_does():
    planning = SimulatedPlanning(make_replanner(default_config()), now=0.0, restart_s=1.0)
    assert planning.alive and planning.last_heard_s == 0.0
    planning.ready(1.0)
    assert planning.last_heard_s == 1.0
    planning.down = True
    assert not planning.ready(2.0) and planning.poll(2.0) == []
    assert not planning.alive and planning.last_heard_s == 1.0
    planning.restart()
    assert planning.alive and planning.last_heard_s is None and planning.restarts == 1
    planning.ready(3.0)
    assert planning.last_heard_s is None  # still starting
    planning.ready(4.0)
    assert planning.last_heard_s == 4.0


def test_a_gps_glitch_moves_the_estimate_not_the_vehicle():
    estimator = PositionEstimator(0.0, np.random.default_rng(0))
    estimator.glitch_ned = np.array([0.0, 2.0, 0.0])
    estimator.update(1.0, np.array([5.0, 1.0, -2.0]), np.zeros(3))
    assert estimator.pos_ned.tolist() == [5.0, 3.0, -2.0]
