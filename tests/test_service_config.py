"""check-config says when a valid config cannot work under avoidd.service: the simulator's
camera socket in /tmp is out of reach with PrivateTmp=yes."""

from __future__ import annotations

from pathlib import Path

from avoidd.check_config import check_config_main

ROOT = Path(__file__).resolve().parent.parent


def _unit_has_private_tmp() -> bool:
    lines = (ROOT / "systemd" / "avoidd.service").read_text().splitlines()
    return "PrivateTmp=yes" in lines


def test_the_shipped_sim_camera_is_warned_about_for_the_service(capsys):
    assert _unit_has_private_tmp()  # what makes /tmp unreachable; drop this test with it
    assert check_config_main(ROOT / "config.yaml") == 0
    out, err = capsys.readouterr()
    assert out.startswith("OK: ")
    (line,) = err.splitlines()
    assert line.startswith("warning: camera.source is sim, socket /tmp/avoidd-camera.sock")
    assert "PrivateTmp=yes" in line and "camera.source: v4l2" in line


def test_a_real_camera_or_a_socket_elsewhere_is_not_warned_about(tmp_path, capsys):
    # /dev/null stands for the camera's node: check-config refuses a device that is not
    # there, or not a character device.
    for camera in ("source: v4l2\n  device: /dev/null",
                   "source: sim\n  sim_socket: /run/avoidd/camera.sock"):
        path = tmp_path / "config.yaml"
        path.write_text(f"camera:\n  {camera}\n")
        assert check_config_main(path) == 0
        assert capsys.readouterr().err == ""
