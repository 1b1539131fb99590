"""MAVProxy tunes avoidd over loopback UDP, as a user would: `avoidd sim` (the autopilot,
routing to the companion), `avoidd run` and MAVProxy as three processes. MAVProxy receives
component 196's state values, fetches its parameters and sets them; the daemon applies them,
keeps them in its params file, and says so to the GCS. Its planner runs in its own process
(OMPL's, with no camera), so a new margin starts a new planner process, which must come up
and answer."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from mavproxy_rig import sim_daemon_and_mavproxy, wait_text
from test_e2e_udp import MAVPROXY, StatusListener

pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed"),
]


class Listener(StatusListener):
    """StatusListener that also keeps avoidd's NAMED_VALUE_FLOATs, with when they were sent."""

    def __init__(self) -> None:
        self.named: list[tuple[float, str, float]] = []
        super().__init__()

    def on_message(self, msg) -> None:
        super().on_message(msg)
        if msg.get_type() == "NAMED_VALUE_FLOAT":
            # When avoidd sent it (its boot clock), not when MAVProxy passed it on.
            self.named.append((msg.time_boot_ms / 1000.0, msg.name, msg.value))


def _wait_file(path: Path, timeout_s: float) -> dict:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if path.exists():
            return yaml.safe_load(path.read_text())
        time.sleep(0.1)
    raise AssertionError(f"{path.name} was never written")


def test_mavproxy_fetches_and_sets_a_parameter_of_component_196(tmp_path):
    params = tmp_path / "params.yaml"
    status = Listener()
    try:
        with sim_daemon_and_mavproxy(tmp_path, "camera:\n  source: none\n"
                                     "recording:\n  flight_logs: false\n"
                                     f"gcs:\n  params_file: \"{params}\"\n", status) as gcs:
            _tune(gcs, status, params)
    finally:
        status.close()


def _tune(gcs, status: Listener, params: Path) -> None:
    end = time.monotonic() + 30
    while status.heartbeats == 0:  # the autopilot routes to 196 once it has heard it
        assert time.monotonic() < end, "avoidd's HEARTBEAT never reached the GCS"
        time.sleep(0.1)
    # The state values reach the GCS through the autopilot and MAVProxy, at 1 Hz.
    time.sleep(3.5)
    states = [(t, v) for t, name, v in status.named if name == "AVD_STATE"]
    assert {name for _, name, _ in status.named} == {
        "AVD_CLEAR", "AVD_STATE", "AVD_SPDCAP", "AVD_CAPWHY", "AVD_MAPAGE"}
    assert len(states) >= 3 and all(v == 0 for _, v in states), status.named  # idle
    gaps = [b[0] - a[0] for a, b in zip(states, states[1:])]
    assert all(0.7 < g < 1.3 for g in gaps), gaps
    gcs.send("set param_ftp 0")
    gcs.send("vehicle 1:196")
    gcs.send("param fetch")
    gcs.wait_for("Received 3 parameters", 30)
    gcs.send("param set AVD_CRUISE_SPD 2.5")
    wait_text(status, "avoidd: AVD_CRUISE_SPD set to 2.5", 15)
    assert _wait_file(params, 5) == {"guidance": {"cruise_speed_m_s": 2.5}}
    start = len(gcs.lines)
    gcs.send("param show AVD_CRUISE_SPD")
    shown = gcs.lines[gcs.wait_for("AVD_CRUISE_SPD ", 10, start)]
    assert shown.split()[-2:] == ["AVD_CRUISE_SPD", "2.5"], shown  # MAVProxy's copy
    gcs.send("param set AVD_MARGIN 5")  # out of range: refused, as the config would
    wait_text(status, "avoidd: AVD_MARGIN refused: planning.margin_m: 5 is out of "
               "range (0 to 1)", 15)
    assert yaml.safe_load(params.read_text()) == {"guidance": {"cruise_speed_m_s": 2.5}}
    wait_text(status, "avoidd: healthy again", 30)  # the first planner answers
    heard = len(status.texts)
    gcs.send("param set AVD_MARGIN 0.2")
    wait_text(status, "avoidd: AVD_MARGIN set to 0.2 (planning.margin_m)", 15)
    end = time.monotonic() + 60
    while "avoidd: healthy again" not in status.texts[heard:]:  # the new one answers
        assert time.monotonic() < end, status.texts[heard:]
        time.sleep(0.1)
    after = status.texts[heard:]
    assert after.index("avoidd: hold: no planner answer yet") < after.index(
        "avoidd: healthy again"), after  # it was a new process, and it came up
    assert _wait_file(params, 5)["planning"] == {"margin_m": 0.2}
