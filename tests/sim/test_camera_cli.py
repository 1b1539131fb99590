"""`avoidd sim camera`: its options, and one line naming what is wrong (exit 2)."""

from __future__ import annotations

import argparse
import asyncio
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from avoidd.sensing.wire import HEADER, unpack_header
from avoidd.sim import camera_cli, cli
from avoidd.sim.ports import free_port

BIN = Path(sys.executable).parent


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="avoidd sim")
    cli.add_arguments(parser)
    return parser.parse_args(["camera", *argv])


def test_a_good_command_line_parses_with_the_daemons_default_socket() -> None:
    config = camera_cli.parse_config(_parse("--master", "tcp:127.0.0.1:5762",
                                            "--world", "worlds/dense_field.yaml",
                                            "--camera-resolution", "640x360",
                                            "--camera-fps", "15"))
    assert config.master == "tcp:127.0.0.1:5762" and config.stream_rate_hz == 50.0
    assert config.camera.model.fps == 15.0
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
    (["--master", "tcp:127.0.0.1:5760", "--world", "worlds/dense_field.yaml",
      "--camera-fps", "0"], "--camera-fps"),
    (["--master", "tcp:127.0.0.1:5760", "--world", "worlds/dense_field.yaml",
      "--camera-fps", "fast"], "--camera-fps"),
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


@pytest.mark.realtime
def test_the_command_serves_frames_of_the_simulators_vehicle(tmp_path) -> None:
    port, sock = free_port(), tmp_path / "camera.sock"
    sim = subprocess.Popen([str(BIN / "avoidd"), "sim", "--tcp-port", str(port)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    camera = subprocess.Popen([str(BIN / "avoidd"), "sim", "camera", "--master",
                               f"tcp:127.0.0.1:{port}", "--world", "worlds/single_obstacle.yaml",
                               "--camera-socket", str(sock), "--camera-resolution", "640x360"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    async def frames() -> list[int]:
        deadline = time.monotonic() + 30.0
        while not sock.exists() and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        reader, writer = await asyncio.open_unix_connection(str(sock))
        stamps = []
        while len(stamps) < 10:
            header = unpack_header(await reader.readexactly(HEADER.size))
            await reader.readexactly(header.payload_bytes)
            stamps.append(header.t_boot_us)
        writer.close()
        return stamps

    try:
        stamps = asyncio.run(asyncio.wait_for(frames(), 60.0))
        steps = np.diff(stamps) * 30 / 1e6  # frames at k / 30 s (late ones skipped)
        assert np.all(steps >= 0.99) and np.allclose(steps, np.round(steps), atol=1e-4)
        camera.terminate()
        assert camera.wait(10) == 0
        assert "following tcp:127.0.0.1" in camera.stderr.read()
    finally:
        for p in (camera, sim):
            if p.poll() is None:
                p.kill()
                p.wait()
