"""bench/speed.py: a faster cruise setting is flown faster (the autopilot's limit raised to
it), as far as the camera's range lets it stop, and safely; a world's safe speed is the
highest clean one with every slower one clean; garbage on the command line gets one line
naming it."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).parents[2] / "bench" / "speed.py"
_spec = importlib.util.spec_from_file_location("bench_speed", _PATH)
assert _spec and _spec.loader
bench = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = bench  # its dataclasses look their module up
_spec.loader.exec_module(bench)


def _row(world, speed, finished=2, collisions=0, mission=10.0):
    return {"world": world, "speed_m_s": speed, "flights": 2, "finished": finished,
            "collisions": collisions, "min_clearance_m": 0.5, "mission_s_p50": mission,
            "top_speed_m_s_p50": speed}


def test_the_safe_speed_is_the_highest_clean_one_below_the_first_failure():
    table = [_row("a", 2.0, mission=20.0), _row("a", 3.0, mission=15.0),
             _row("a", 4.0, mission=12.0), _row("a", 5.0, collisions=1),
             _row("a", 6.0, mission=9.0),  # clean again, but above a failure: not safe
             _row("b", 2.0, finished=1), _row("b", 3.0)]
    safe = bench.safe_speeds(table)
    assert safe == {"a": 4.0, "b": None}
    assert bench.time_ratios(table, safe) == {"a": 0.8, "b": None}


def test_a_faster_cruise_is_flown_faster_and_no_faster_than_the_camera_can_stop_in():
    """Seed 1 of single_obstacle: cruising at 5 m/s the vehicle met the wall at the camera's
    range at 4 m/s and stopped 0.33 m from it, turning a corner of the airframe into it;
    the range cap holds it to what it can stop in after a map's latency."""
    slow = bench.fly(("single_obstacle", 3.0, 1, "model", 120.0))
    fast = bench.fly(("single_obstacle", 5.0, 1, "model", 120.0))
    assert slow.finished and fast.finished and not fast.collided, (slow, fast)
    assert fast.min_clearance_m > 0.1
    # Over the ground, in this seed's 1 m/s wind: faster, but not at 5 m/s.
    assert slow.top_speed_m_s + 0.3 < fast.top_speed_m_s < 4.2
    assert fast.mission_s < slow.mission_s


@pytest.mark.parametrize("argv, says", [
    (["--speeds", "fast"], "--speeds: 'fast'"),
    (["--speeds", "3,40"], "0.5..20 m/s"),
    (["--worlds", "moon"], "--worlds: moon not shipped"),
    (["--seeds", "0"], "--seeds must be at least 1"),
])
def test_garbage_on_the_command_line_gets_one_line(argv, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        bench.main(argv)
    assert exit_.value.code == 2
    assert says in capsys.readouterr().err
