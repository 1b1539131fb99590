"""bench/sitl.py's parts that need no SITL: SIM_STATE into the true track, the requests that
make SITL send it, the takeover and kill figures, the summary, and the command lines."""

from __future__ import annotations

import argparse
import math
import sys
from argparse import Namespace
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from avoidd.config import config_from_mapping  # noqa: E402
from avoidd.geo import GeoPoint, ned_to_geo  # noqa: E402
from avoidd.mavlink.codec import Codec, mavlink  # noqa: E402
from avoidd.mavlink.copter import CopterMode  # noqa: E402
from avoidd.sim.assessment import Clearance  # noqa: E402
from avoidd.sim.cli import add_arguments, parse_config  # noqa: E402
from avoidd.sim.scenario import CAMERA_FPS, Scenario, TrackVerdict, scenario_source  # noqa: E402
from avoidd.sim.track import TrackSample  # noqa: E402
from bench import sitl  # noqa: E402
from bench.sitl_judge import (  # noqa: E402
    SitlRun,
    estimate_error_m,
    overshoot,
    row,
    stop_time_s,
    summary,
)
from bench.sitl_truth import ASK_EVERY_S, TRUTH_HZ, SitlTruth  # noqa: E402

HOME = GeoPoint(45.0628, 7.659, 240.0)
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def _wire(msg, system: int = 1, component: int = 1):
    """`msg` as it arrives from (system, component): packed and parsed again."""
    return Codec(255, 1).decode(Codec(system, component).encode(msg))[0]


def _heartbeat(mode: int, armed: bool):
    return _wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        ARMED if armed else mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
        mavlink.MAV_STATE_ACTIVE, 3))


def _sim_state(north: float, east: float, up: float, vn: float = 0.0, *, int_fields=True):
    p = ned_to_geo(HOME, north, east, -up)
    lat, lon = round(p.lat_deg * 1e7), round(p.lon_deg * 1e7)
    return _wire(mavlink.MAVLink_sim_state_message(
        1, 0, 0, 0, 0.0, 0.0, 0.3, 0, 0, 0, 0, 0, 0, float(lat), float(lon), p.alt_m, 0, 0,
        vn, 0.0, 0.0, lat if int_fields else 0, lon if int_fields else 0))


def _system_time(boot_ms: int):
    return _wire(mavlink.MAVLink_system_time_message(0, boot_ms))


def _flying_truth() -> SitlTruth:
    truth = SitlTruth(HOME)
    truth.observe(_heartbeat(CopterMode.GUIDED, True), 100.0)
    truth.observe(_system_time(5000), 100.02)  # 20 ms on the way
    truth.observe(_system_time(5100), 100.105)  # 5 ms: the least delayed sets the clock
    return truth


def test_sim_state_becomes_a_true_sample_in_ned_about_home_on_the_boot_clock():
    truth = _flying_truth()
    truth.observe(_sim_state(3.0, -1.5, 2.0, vn=1.2), 100.205)
    [s] = truth.track
    assert (s.north_m, s.east_m, s.down_m) == pytest.approx((3.0, -1.5, -2.0), abs=0.02)
    assert s.t_s == pytest.approx(5.2, abs=1e-6)
    assert s.vn_m_s == pytest.approx(1.2) and s.yaw_rad == pytest.approx(0.3)
    assert s.mode == CopterMode.GUIDED and s.armed and not s.landed


def test_the_float_position_fields_in_degrees_e7_are_read_when_the_int_ones_are_empty():
    truth = _flying_truth()
    truth.observe(_sim_state(10.0, 4.0, 1.0, int_fields=False), 100.3)
    s = truth.track[-1]
    assert (s.north_m, s.east_m) == pytest.approx((10.0, 4.0), abs=0.05)


def test_landed_follows_extended_sys_state_and_no_sample_comes_before_the_clock():
    truth = SitlTruth(HOME)
    truth.observe(_heartbeat(CopterMode.GUIDED, True), 1.0)
    truth.observe(_sim_state(0, 0, 0), 1.01)
    assert truth.track == []  # no time_boot_ms heard yet
    truth.observe(_system_time(1000), 1.02)
    truth.observe(_wire(mavlink.MAVLink_extended_sys_state_message(
        0, mavlink.MAV_LANDED_STATE_ON_GROUND)), 1.03)
    truth.observe(_sim_state(0, 0, 0), 1.04)
    assert truth.track[-1].landed
    truth.observe(_wire(mavlink.MAVLink_extended_sys_state_message(
        0, mavlink.MAV_LANDED_STATE_IN_AIR)), 1.05)
    truth.observe(_sim_state(0, 0, 1), 1.06)
    assert not truth.track[-1].landed


def test_only_the_daemons_texts_are_kept_and_other_vehicles_are_ignored():
    truth = _flying_truth()
    text = mavlink.MAVLink_statustext_message(6, b"avoidd: mission loaded")
    truth.observe(_wire(text, 1, mavlink.MAV_COMP_ID_OBSTACLE_AVOIDANCE), 101.0)
    truth.observe(_wire(mavlink.MAVLink_statustext_message(6, b"PreArm: x"), 1, 1), 101.0)
    truth.observe(_wire(mavlink.MAVLink_sim_state_message(*[0] * 23), 2, 1), 101.0)
    assert [t.text for t in truth.texts] == ["avoidd: mission loaded"]
    assert truth.said("mission loaded") and truth.track == []


def test_requests_ask_for_the_truth_until_it_flows_and_not_more_often_than_every_two_s():
    truth = _flying_truth()
    mav = Codec(255, 191).mav
    first = truth.due_requests(100.0, mav)
    asked = {m.param1: m.param2 for m in first}
    assert all(m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL for m in first)
    assert asked[mavlink.MAVLINK_MSG_ID_SIM_STATE] == pytest.approx(1e6 / TRUTH_HZ)
    assert mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE in asked
    assert truth.due_requests(100.0 + ASK_EVERY_S / 2, mav) == []
    assert truth.due_requests(100.0 + ASK_EVERY_S, mav)  # still nothing came: again
    t = 103.0
    for k in range(int(TRUTH_HZ)):
        truth.observe(_sim_state(0.01 * k, 0, 1), t + k / TRUTH_HZ)
    assert truth.flowing(t + 1.0)
    assert truth.due_requests(t + 1.0, mav) == []


def _track(speeds: list[float], dt: float = 0.1) -> list[TrackSample]:
    out, north = [], 0.0
    for i, v in enumerate(speeds):
        out.append(TrackSample(i * dt, north, 0.0, -2.0, v, 0.0, 0.0, 0.0, 4, True, False))
        north += v * dt
    return out


def test_stop_time_is_from_the_selection_to_the_first_sample_at_rest():
    track = _track([2.0] * 10 + [1.0, 0.5, 0.2, 0.05, 0.0])
    assert stop_time_s(track, 0.5) == pytest.approx(0.8)
    assert stop_time_s(_track([2.0] * 5), 0.1) is None


def test_overshoot_is_measured_from_the_last_sample_before_the_kill():
    track = _track([1.0] * 10 + [2.0] * 10 + [-1.0] * 5)
    o = overshoot(track, 0.95)
    assert o.speed_m_s == pytest.approx(1.0)
    assert o.furthest_m == pytest.approx(0.1 + 2.0 * 1.0, abs=1e-9)
    assert o.rest_m == pytest.approx(o.furthest_m - 0.4, abs=1e-9)
    assert overshoot(track, 10.0) is None


def test_summary_counts_the_flights_meant_to_finish_and_takes_the_worst_figures():
    runs = [SitlRun("dense_field", "mission", True, None),
            SitlRun("dense_field", "takeover", False, None, takeover_stop_s=1.5),
            SitlRun("single_obstacle", "kill9", False, None,
                    kill=overshoot(_track([1.0] * 10 + [2.0] * 5), 0.95))]
    s = summary(runs)
    assert (s["runs"], s["finished"], s["collisions"]) == (2, 1, 0)
    assert s["takeover_stop_s"] == 1.5 and s["kill9_overshoot_m"] == pytest.approx(0.9)
    assert s["min_clearance_m"] is None
    assert [f["kind"] for f in s["per_flight"]] == ["mission", "takeover", "kill9"]


def test_ports_command_line_and_daemon_config():
    assert sitl.sitl_ports(2) == (5780, 5782, 5783)
    argv = sitl.sitl_argv(Path("/x/arducopter"), "a.parm,b.parm", 2, HOME)
    assert argv[argv.index("--home") + 1] == "45.0628,7.659,240.0,0"
    assert argv[argv.index("-I") + 1] == "2" and "a.parm,b.parm" in argv
    config = config_from_mapping(yaml.safe_load(sitl.daemon_config(5782, "/tmp/c.sock")))
    assert config.link.url == "tcp:127.0.0.1:5782"
    assert (config.camera.source, config.camera.sim_socket) == ("sim", "/tmp/c.sock")
    camera = sitl.camera_argv(Path("w.yaml"), 5783, "/tmp/c.sock")
    # The camera renders what the daemon expects: the scenario suite's mode.
    assert camera[camera.index("--camera-resolution") + 1] == \
        f"{config.camera.width}x{config.camera.height}"
    assert (config.camera.fx, config.camera.cy) == (320.0, 180.0)
    assert float(camera[camera.index("--camera-fps") + 1]) == CAMERA_FPS
    assert camera[camera.index("--master") + 1] == "tcp:127.0.0.1:5783"
    binary = Path("/src/ardupilot/build/sitl/bin/arducopter")
    assert sitl.default_defaults(binary) == \
        Path("/src/ardupilot/Tools/autotest/default_params/copter.parm")
    default = config_from_mapping(yaml.safe_load(sitl.daemon_config(5782, "/tmp/c.sock")))
    assert default.guidance == config.guidance
    fast = config_from_mapping(yaml.safe_load(sitl.daemon_config(5782, "/tmp/c.sock", 4.0, 0.0)))
    assert (fast.guidance.cruise_speed_m_s, fast.guidance.map_budget_m) == (4.0, 0.0)
    assert fast.guidance.max_lead_m == default.guidance.max_lead_m


def test_the_open_leg_for_kill_flights_is_a_straight_unobstructed_leg():
    args = sitl.parse_args(["--autopilot", "sim", "--kill-world", str(sitl.OPEN_LEG),
                            "--cruise-m-s", "4", "--map-budget-m", "0"])
    assert (args.cruise_m_s, args.map_budget_m) == (4.0, 0.0)
    spec, items = scenario_source(Scenario(str(sitl.OPEN_LEG), 0))
    assert not spec.obstacles and not spec.moving
    assert [it.command for it in items[1:]] == [22, 16, 21]


def test_the_same_rig_on_avoidd_sim_needs_no_sitl_binary_and_puts_every_client_on_one_port(
        monkeypatch):
    monkeypatch.delenv("ARDUCOPTER", raising=False)
    with pytest.raises(SystemExit):
        sitl.parse_args(["--quick"])  # SITL needs its binary
    args = sitl.parse_args(["--autopilot", "sim", "--quick"])
    assert (args.autopilot, args.out) == ("sim", Path("out/sitl-sim"))
    assert sitl.flights(args) == [("dense_field", "mission"), ("dense_field", "takeover")]
    assert sitl.autopilot_ports("sim", 2) == (5780, 5780, 5780)
    assert sitl.autopilot_ports("sitl", 2) == sitl.sitl_ports(2)
    argv = sitl.sim_argv(5780, HOME)
    assert argv[argv.index("sim") - 1:argv.index("sim") + 1] == ["avoidd", "sim"]
    assert argv[argv.index("--tcp-port") + 1] == "5780"
    assert argv[argv.index("--home") + 1] == "45.0628,7.659,240.0"
    # The pilot cannot set GUID_TIMEOUT on it (no parameter protocol): it starts with it.
    assert float(argv[argv.index("--guid-timeout-s") + 1]) == sitl.GUID_TIMEOUT_S
    assert "--world" not in argv  # the external camera is the one the daemon reads
    parser = argparse.ArgumentParser()
    add_arguments(parser)  # the simulator takes these options, and these values
    config = parse_config(parser.parse_args(argv[argv.index("sim") + 1:]))
    assert (config.tcp_port, config.options.home, config.camera) == (5780, HOME, None)
    assert config.options.guid_timeout_s == sitl.GUID_TIMEOUT_S


def test_quick_is_dense_field_and_the_takeover_and_the_full_set_ends_with_the_kill():
    quick = Namespace(quick=True)
    assert sitl.flights(quick) == [("dense_field", "mission"), ("dense_field", "takeover")]
    full = Namespace(quick=False, worlds=list(sitl.WORLDS), takeover=True, kill=True,
                     kill_world="single_obstacle")
    kinds = sitl.flights(full)
    assert [w for w, k in kinds if k == "mission"] == list(sitl.WORLDS)
    assert kinds[-2:] == [("dense_field", "takeover"), ("single_obstacle", "kill9")]


def test_the_ekf_estimate_is_recorded_beside_the_truth_and_its_error_measured():
    truth = _flying_truth()
    truth.observe(_sim_state(3.0, -1.5, 2.0), 100.205)
    local = mavlink.MAVLink_local_position_ned_message(5210, 3.3, -1.1, -2.0, 0, 0, 0)
    truth.observe(_wire(local), 100.215)
    [(t_s, estimate, true)] = truth.estimates
    assert t_s == pytest.approx(5.21) and estimate == pytest.approx((3.3, -1.1, -2.0))
    assert estimate_error_m(truth.estimates) == pytest.approx(0.5, abs=0.02)
    assert estimate_error_m([]) is None


def test_a_flight_that_never_left_the_ground_says_so_instead_of_an_infinite_clearance():
    grounded = TrackVerdict(Clearance(math.inf, None, 0), [], math.nan, math.nan, math.nan, [])
    run = SitlRun("narrow_corridor", "mission", False, grounded, error="no 'mission finished'")
    assert "never airborne" in row(run) and "inf" not in row(run)
    assert "min_clearance_m" not in summary([run])["per_flight"][0]
