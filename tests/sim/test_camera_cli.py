"""`avoidd sim camera`: its options, and one line naming what is wrong (exit 2)."""

from __future__ import annotations

import argparse

import pytest

from avoidd.sim import camera_cli, cli


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="avoidd sim")
    cli.add_arguments(parser)
    return parser.parse_args(["camera", *argv])


def test_a_good_command_line_parses_with_the_daemons_default_socket() -> None:
    config = camera_cli.parse_config(_parse("--master", "tcp:127.0.0.1:5762",
                                            "--world", "worlds/dense_field.yaml",
                                            "--camera-resolution", "640x360"))
    assert config.master == "tcp:127.0.0.1:5762" and config.stream_rate_hz == 50.0
    assert config.camera.socket_path == "/tmp/avoidd-camera.sock"
    assert (config.camera.model.width, config.camera.model.height) == (640, 360)
    assert camera_cli.parse_config(_parse("--master", "udpin:0.0.0.0:14550", "--world",
                                          "worlds/dense_field.yaml", "--stream-rate-hz",
                                          "0")).stream_rate_hz is None


@pytest.mark.parametrize(("argv", "option"), [
    (["--master", "tpc:127.0.0.1:5760", "--world", "worlds/dense_field.yaml"], "--master"),
    (["--master", "tcp:127.0.0.1", "--world", "worlds/dense_field.yaml"], "--master"),
    (["--master", "tcp:127.0.0.1:5760", "--world", "no/such/world.yaml"], "--world"),
    (["--master", "tcp:127.0.0.1:5760"], "--world"),
    (["--master", "tcp:127.0.0.1:5760", "--world", "worlds/dense_field.yaml",
      "--stream-rate-hz", "-5"], "--stream-rate-hz"),
    (["--master", "tcp:127.0.0.1:5760", "--world", "worlds/dense_field.yaml",
      "--camera-resolution", "10x10"], "--camera-resolution"),
])
def test_bad_values_exit_2_with_one_line_naming_the_option(argv, option, capsys) -> None:
    assert cli.main(_parse(*argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"avoidd sim camera: error: {option}: ")


def test_a_bad_world_file_names_its_line(tmp_path, capsys) -> None:
    world = tmp_path / "bad.yaml"
    world.write_text("home: {lat_deg: 45.0, lon_deg: 7.0, alt_m: 240.0}\nobstacles:\n"
                     "  - {type: box, center_ned: [1, 2], size_m: [1, 1, 1]}\n")
    assert cli.main(_parse("--master", "tcp:127.0.0.1:5760", "--world", str(world))) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--world" in err and "bad.yaml" in err
