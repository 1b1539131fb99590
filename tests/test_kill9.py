"""kill -9 of the daemon mid-mission, as separate processes over loopback UDP: `avoidd sim`
(GUID_TIMEOUT 0.5 s, as the README asks), `avoidd run` and MAVProxy. The vehicle must stop
within its stopping distance, and the daemon started again (as systemd would) must not take
the vehicle back until the pilot selects GUIDED again."""

from __future__ import annotations

import math
import time

import pytest
from test_e2e_udp import MAVPROXY, _track, _wait_track, armed_in_guided

from avoidd.config import default_config
from avoidd.mavlink.copter import CopterMode
from avoidd.sim.options import SimOptions
from avoidd.sim.position_control import BRAKE_ACCEL_FRACTION

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed"),
]

GUID_TIMEOUT_S = 0.5


def _speed(sample) -> float:
    return math.hypot(sample.vn_m_s, sample.ve_m_s)


def test_kill_9_mid_mission_stops_the_vehicle_and_a_restart_waits_for_guided(tmp_path):
    with armed_in_guided(tmp_path, ["--guid-timeout-s", str(GUID_TIMEOUT_S)]) as rig:
        track_path, gcs = rig.track_path, rig.gcs
        cruising = _wait_track(track_path, lambda t: _speed(t[-1]) > 2.0, 60, "cruise")
        rig.daemon.proc.kill()  # SIGKILL: no final setpoint, no goodbye
        at_kill = cruising[-1]
        v = _speed(at_kill)
        time.sleep(6.0)
        stopped = _track(track_path)
        after = [s for s in stopped if s.t_s > at_kill.t_s]
        last = after[-1]
        assert _speed(last) < 0.1 and last.armed and not last.landed
        assert last.mode == CopterMode.GUIDED
        furthest = max(math.hypot(s.north_m - at_kill.north_m, s.east_m - at_kill.east_m)
                       for s in after)
        brake = BRAKE_ACCEL_FRACTION * SimOptions().max_accel_m_s2
        bound = (v * GUID_TIMEOUT_S + v * v / (2 * brake)
                 + default_config().guidance.max_lead_m)
        assert furthest <= bound, (furthest, bound, v)
        # systemd's restart: a new daemon under a vehicle flying in GUIDED.
        rig.start("avoidd run again", rig.run)
        rig.status.wait_for("select GUIDED again", 30)
        held = _track(track_path)[-1]
        time.sleep(3.0)
        still = _track(track_path)[-1]
        assert still.setpoints_received == held.setpoints_received, "it took over by itself"
        assert math.hypot(still.north_m - held.north_m, still.east_m - held.east_m) < 0.3
        gcs.send("mode loiter")
        _wait_track(track_path, lambda t: t[-1].mode == CopterMode.LOITER, 10, "LOITER")
        gcs.send("mode guided")
        rig.status.wait_for("avoidd: mission", 10)
        _wait_track(track_path, lambda t: t[-1].setpoints_received > still.setpoints_received,
                    10, "setpoints after GUIDED")
        _wait_track(track_path, lambda t: t[-1].landed and not t[-1].armed, 120, "landing")
