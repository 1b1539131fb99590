"""The planner process: maps and requests in, a path out, a clean exit with no nanobind
leak report and no OMPL chatter on stdout."""

from __future__ import annotations

import queue
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, "tests/perception")
    from perception_rig import Rig, world_from_yaml, WALL_3M
    from avoidd.clock import Clock
    import functools
    from avoidd.config import default_config
    from avoidd.planning.process import PlannerProcess
    from avoidd.settings_from_config import make_replanner
    from avoidd.planning.replanner import PathUpdate

    rig = Rig(world_from_yaml(WALL_3M), noise=False)
    for i in range(20):
        rig.frame(i / 30, (0.0, 0.0, -1.5))
    export = rig.pipeline.map.export(1.0)
    planner = PlannerProcess(functools.partial(make_replanner, default_config()), Clock())
    planner.start()
    planner.submit_map(export, 0.0)
    planner.request(7, (0.0, 0.0, -1.5), (6.0, 0.0, -1.5), 0.0)
    updates, end = [], time.monotonic() + 60
    while time.monotonic() < end and not any(isinstance(u, PathUpdate) for u in updates):
        planner.progress((0.0, 0.0, -1.5), (0.0, 0.0, -1.5), (0.0, 0.0, 0.0), 0.0)
        updates += planner.poll(0.0)
        time.sleep(0.02)
    planner.stop()
    path = next(u for u in updates if isinstance(u, PathUpdate))
    print("leg", path.leg_id, "points", len(path.path.points), "alive", planner.alive)
    around = max(abs(p[1]) for p in path.path.points) > 2.5
    over = min(p[2] for p in path.path.points) < -3.0
    print("around or over", around or over)
""")


def test_the_planner_process_plans_around_a_wall_and_exits_cleanly() -> None:
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert lines[0].startswith("leg 7 points") and lines[0].endswith("alive False"), lines
    # The wall across the straight line at 3 m is seen 2.9 m either side (the field of view):
    # the path goes over it or round what is seen of it.
    assert lines[1] == "around or over True", lines
    assert "leaked" not in result.stderr, result.stderr[-2000:]
    assert len(lines) == 2, result.stdout  # nothing else on stdout: OMPL's log is routed


RESTART = textwrap.dedent("""
    import time
    from avoidd.clock import Clock
    import functools
    from avoidd.config import default_config
    from avoidd.planning.process import PlannerProcess
    from avoidd.settings_from_config import make_replanner

    def wait(cond, s=60):
        end = time.monotonic() + s
        while time.monotonic() < end and not cond():
            time.sleep(0.02)
        return cond()

    clock = Clock()
    planner = PlannerProcess(functools.partial(make_replanner, default_config()), clock)
    print("before start", planner.last_heard_s)
    planner.start()
    print("heard", wait(lambda: planner.last_heard_s is not None))
    planner._proc.kill()  # a crash
    print("dead", wait(lambda: not planner.alive, 5))
    stale = clock.now() - planner.last_heard_s
    time.sleep(0.3)
    print("silent", clock.now() - planner.last_heard_s > stale + 0.25)
    planner.restart()
    print("again", wait(lambda: planner.alive and planner.last_heard_s is not None
                        and clock.now() - planner.last_heard_s < 0.5))
    planner.stop()
    print("stopped", not planner.alive)
""")


def test_a_crashed_planner_shows_silent_and_restarts() -> None:
    # What the health check reads (avoidd.safety.health): alive, and when the loop last ran.
    result = subprocess.run([sys.executable, "-c", RESTART], cwd=ROOT, capture_output=True,
                            text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.split() == ["before", "start", "None", "heard", "True", "dead", "True",
                                     "silent", "True", "again", "True", "stopped", "True"], \
        result.stdout


class _Queue:
    """Empty, and records whether anyone waited on it."""

    def __init__(self) -> None:
        self.waited = False

    def get_nowait(self):
        raise queue.Empty

    def get(self, timeout: float):
        self.waited = True
        raise queue.Empty


class _Replanner:
    has_work = True


def test_the_loop_waits_for_messages_only_when_it_has_no_work() -> None:
    # After a brake the replan is pending: the loop must plan it, not wait for a message.
    from avoidd.planning.process import _drain

    maps, inbox = _Queue(), _Queue()
    _drain(maps, inbox, _Replanner(), wait=False)
    assert not inbox.waited
    _drain(maps, inbox, _Replanner(), wait=True)
    assert inbox.waited
