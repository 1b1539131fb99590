"""OMPL's messages go to Python logging, never to stdout; a plan leaves no nanobind leak."""

from __future__ import annotations

import logging
import subprocess
import sys
import textwrap
from pathlib import Path

import shipped_settings
from ompl import util as ou
from planning_scenes import wall_with_gap, world_of

from avoidd.planning import ompl_log
from avoidd.planning.ompl_planner import OmplPlanner

REPO = Path(__file__).resolve().parents[2]


def test_ompl_messages_reach_logging_not_the_terminal(capfd, caplog):
    ompl_log.route_ompl_log()
    with caplog.at_level(logging.DEBUG, logger="avoidd.planning.ompl"):
        ou.OMPL_WARN("a warning from OMPL")
        ou.OMPL_ERROR("an error from OMPL")
        ompl_log.drain()
        world = world_of(wall_with_gap(), (0.0, 0.0, -1.5), (6.0, 0.0, -1.5))
        OmplPlanner(shipped_settings.planner(planner="aorrtc", staged=False)).plan(
            (0.0, 0.0, -1.5), (6.0, 0.0, -1.5), world, 0.1)
    out, err = capfd.readouterr()
    assert "OMPL" not in out + err and "AORRTC" not in out + err
    assert "Info:" not in out and "Debug:" not in out
    records = [(r.levelno, r.getMessage()) for r in caplog.records
               if r.name == "avoidd.planning.ompl"]
    assert (logging.WARNING, "a warning from OMPL") in records
    assert (logging.ERROR, "an error from OMPL") in records


def test_message_parsing():
    text = ("Info:    RRTConnect: Created 5 states\n"
            "Warning: first line\n         at line 53 in Console.cpp\n"
            "  and its continuation\n"
            "Error:   broken\n         at line 50 in Console.cpp\n")
    assert ompl_log._messages(text) == [
        (logging.DEBUG, "RRTConnect: Created 5 states"),
        (logging.WARNING, "first line and its continuation"),
        (logging.ERROR, "broken")]


def test_planning_then_exiting_reports_no_leak():
    script = textwrap.dedent("""
        import sys
        sys.path[:0] = ["tests", "tests/planning"]
        from planning_scenes import SETTINGS, wall_with_gap, world_of
        from avoidd.planning.registry import make_planner
        world = world_of(wall_with_gap(), (0.0, 0.0, -1.5), (6.0, 0.0, -1.5))
        for name in ("informed_rrt_star", "rrt_connect", "aorrtc", "bit_star"):
            planner = make_planner(name, SETTINGS)
            path = planner.plan((0.0, 0.0, -1.5), (6.0, 0.0, -1.5), world, 0.2)
            planner.refine(path, world, 0.05)
        print("planned", path.source)
    """)
    run = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "planned" in run.stdout
    assert "leaked" not in run.stderr, run.stderr
    assert "Info:" not in run.stdout + run.stderr
