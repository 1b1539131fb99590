"""`avoidd sim` arguments: defaults, parsing, one-line errors naming the option."""

from __future__ import annotations

import argparse

import pytest

from avoidd.geo import GeoPoint
from avoidd.sim import cli


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_defaults() -> None:
    config = cli.parse_config(_parse())
    assert config.tcp_port == 5760 and config.udp_out == [] and config.time_scale == 1.0
    assert config.options.home == GeoPoint(45.0628, 7.659, 240.0)
    assert config.options.ekf_ready_s == 5.0 and config.track is None
    assert not config.options.streams_on_request
    assert cli.parse_config(_parse("--streams-on-request")).options.streams_on_request


def test_values(tmp_path) -> None:
    config = cli.parse_config(_parse(
        "--tcp-port", "0", "--udp-out", "127.0.0.1:14550", "--udp-out", "localhost:14560",
        "--time-scale", "4", "--position-noise-m", "0.3", "--wind-speed-m-s", "5",
        "--wind-from-deg", "270", "--gust-m-s", "1.5", "--ekf-ready-s", "2",
        "--home", "46.1,8.2,300", "--seed", "9", "--track", str(tmp_path / "t.jsonl")))
    o = config.options
    assert config.tcp_port is None  # 0 disables TCP
    assert config.udp_out == [("127.0.0.1", 14550), ("localhost", 14560)]
    assert config.time_scale == 4.0 and config.track == tmp_path / "t.jsonl"
    assert (o.position_noise_m, o.wind_speed_m_s, o.wind_from_deg, o.gust_m_s,
            o.ekf_ready_s, o.seed) == (0.3, 5.0, 270.0, 1.5, 2.0, 9)
    assert o.home == GeoPoint(46.1, 8.2, 300.0)


@pytest.mark.parametrize(("argv", "option"), [
    (["--tcp-port", "70000"], "--tcp-port"),
    (["--tcp-port", "x"], "--tcp-port"),
    (["--udp-out", "nohost"], "--udp-out"),
    (["--udp-out", "h:0"], "--udp-out"),
    (["--time-scale", "0"], "--time-scale"),
    (["--time-scale", "nan"], "--time-scale"),
    (["--position-noise-m", "-1"], "--position-noise-m"),
    (["--gust-m-s", "-0.1"], "--gust-m-s"),
    (["--wind-speed-m-s", "fast"], "--wind-speed-m-s"),
    (["--ekf-ready-s", "-2"], "--ekf-ready-s"),
    (["--home", "45,7"], "--home"),
    (["--home", "95,7,100"], "--home"),
    (["--seed", "1.5"], "--seed"),
    (["--track", "/nonexistent/dir/t.jsonl"], "--track"),
])
def test_bad_values_exit_2_with_one_line_naming_the_option(argv, option, capsys) -> None:
    assert cli.main(_parse(*argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"avoidd sim: error: {option}: ")
