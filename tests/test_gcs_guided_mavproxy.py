"""MAVProxy's `guided LAT LON ALT` against `avoidd sim` and `avoidd run` over loopback UDP,
as three processes: the simulated autopilot takes the MISSION_ITEM_INT (current=2) as
ArduPilot does, and avoidd learns the goal, from the autopilot's POSITION_TARGET_GLOBAL_INT
(the item addressed to component 1) or from MAVProxy's item itself (addressed to component
0, the autopilot forwards it), and says it flies it, then that it reached it. The daemon
flies blind here (no camera, the straight-line planner): what is tested is the goal's way
from the GCS to the daemon, not the avoidance (tests/flight)."""

from __future__ import annotations

import time

import pytest
from mavproxy_rig import sim_daemon_and_mavproxy, wait_text
from test_e2e_udp import MAVPROXY, StatusListener

from avoidd.geo import ned_to_geo
from avoidd.sim.options import SimOptions

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed"),
]


def test_mavproxy_guided_goal_is_flown_by_avoidd(tmp_path):
    goal = ned_to_geo(SimOptions().home, 15.0, 5.0, 0.0)
    back = ned_to_geo(SimOptions().home, 0.0, 10.0, 0.0)
    status = StatusListener()
    try:
        with sim_daemon_and_mavproxy(tmp_path, "camera:\n  source: none\n"
                                     "planning:\n  planner: straight_line\n"
                                     "recording:\n  flight_logs: false\n", status) as gcs:
            _fly_goals(gcs, status, goal, back)
    finally:
        status.close()


def _fly_goals(gcs, status: StatusListener, goal, back) -> None:
    wait_text(status, "avoidd: healthy again", 60)
    gcs.send("mode guided")
    gcs.wait_for("GUIDED", 10)
    end = time.monotonic() + 30
    while True:  # arming waits for the EKF, as on ArduPilot
        start = len(gcs.lines)
        gcs.send("arm throttle")
        time.sleep(1.0)
        if any("ARMED" in line for line in gcs.lines[start:]):
            break
        assert time.monotonic() < end, gcs.lines[-20:]
    gcs.send("takeoff 4")
    time.sleep(6.0)
    # Addressed to the autopilot's component, as Mission Planner and QGroundControl
    # address it: the autopilot keeps it, and avoidd learns it from the autopilot's
    # POSITION_TARGET_GLOBAL_INT alone.
    gcs.send("set target_component 1")
    gcs.send(f"guided {goal.lat_deg:.7f} {goal.lon_deg:.7f} 4")
    wait_text(status, "avoidd: goal from GCS: flying to", 15)
    wait_text(status, "avoidd: goal from GCS reached, holding", 60)
    # MAVProxy's default, component 0: the autopilot forwards it to avoidd as well.
    heard = len(status.texts)
    gcs.send("set target_component 0")
    gcs.send(f"guided {back.lat_deg:.7f} {back.lon_deg:.7f} 6")
    end = time.monotonic() + 60
    while "avoidd: goal from GCS reached, holding" not in status.texts[heard:]:
        assert time.monotonic() < end, status.texts[heard:]
        time.sleep(0.1)
    assert any("goal from GCS: flying to" in t for t in status.texts[heard:])
