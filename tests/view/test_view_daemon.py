"""The view in the daemon: off by default and then foxglove is never imported; on without
the extra, one clear line naming the setting and the extra."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from avoidd.app import _view_publisher_class
from avoidd.config import ConfigError, default_config

ROOT = Path(__file__).resolve().parents[2]


def _view_on():
    config = default_config()
    return dataclasses.replace(config, view=dataclasses.replace(config.view, enabled=True))


def test_the_daemon_with_the_view_off_never_imports_foxglove():
    code = ("import sys, dataclasses\n"
            "from avoidd.app import Daemon\n"
            "from avoidd.config import default_config\n"
            "from avoidd.systemd_notify import Notifier\n"
            "c = default_config()\n"
            "c = dataclasses.replace(c, camera=dataclasses.replace(c.camera, source='none'),\n"
            "    recording=dataclasses.replace(c.recording, flight_logs=False))\n"
            "d = Daemon(c, notifier=Notifier(None))\n"
            "assert d.view is None and d._view_publisher is None\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('foxglove', 'mcap')\n"
            "             or m == 'avoidd.view.publisher')\n"
            "assert not bad, bad\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                            text=True, timeout=120, env={"PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr[-2000:]


def test_the_view_on_without_the_extra_is_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)  # as if not installed
    monkeypatch.delitem(sys.modules, "avoidd.view.publisher", raising=False)
    with pytest.raises(ConfigError) as err:
        _view_publisher_class(_view_on())
    text = str(err.value.with_source("config.yaml"))
    assert text == ("config.yaml: view.enabled: needs the 'view' extra (foxglove-sdk is not "
                    "installed): pip install 'avoidd[view]'")


def test_the_view_on_with_the_extra_gives_the_publisher():
    pytest.importorskip("foxglove", reason="the view extra is not installed")
    assert _view_publisher_class(_view_on()).__name__ == "FoxglovePublisher"
    assert _view_publisher_class(default_config()) is None


def _config_file(tmp_path: Path, view: dict) -> Path:
    import yaml

    from avoidd.sim.ports import free_port

    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump({
        "link": {"url": f"udpin:127.0.0.1:{free_port()}"},
        "camera": {"source": "none"},
        "planning": {"planner": "straight_line"},
        "recording": {"flight_logs": False},
        "view": {"enabled": True, **view},
    }))
    return path


def _daemon(config: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "avoidd", "run", "--config", str(config)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={"PYTHONPATH": str(ROOT)})


def test_avoidd_run_with_a_view_port_in_use_exits_2_in_one_line(tmp_path):
    pytest.importorskip("foxglove", reason="the view extra is not installed")
    import socket

    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        daemon = _daemon(_config_file(tmp_path, {"port": port}))
        out, err = daemon.communicate(timeout=120)
    assert daemon.returncode == 2, err
    lines = [line for line in err.splitlines() if line.startswith("avoidd:")]
    assert len(lines) == 1 and lines[0].startswith(
        f"avoidd: view: cannot serve on 127.0.0.1:{port}"), err


@pytest.mark.realtime
def test_avoidd_run_serves_the_view_from_its_config_and_says_why_it_does_not_fly(tmp_path):
    """No autopilot on the link: the view still comes up and shows the verdict."""
    pytest.importorskip("foxglove", reason="the view extra is not installed")
    pytest.importorskip("websockets", reason="the test client needs websockets")
    import asyncio
    import re
    import signal

    from view_testing import ViewClient

    daemon = _daemon(_config_file(tmp_path, {"port": 0}))
    try:
        assert daemon.stderr is not None
        url = None
        for line in daemon.stderr:
            found = re.search(r"live view on (ws://\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url, "no live view line"

        async def watch() -> dict:
            client = await ViewClient.connect(url)
            try:
                await client.subscribe_all()
                return await client.collect(lambda got: "/avoidd/health" in got, 30.0)
            finally:
                await client.close()

        got = asyncio.run(watch())
        (_, health), *_ = got["/avoidd/health"]
        assert health["action"] == "stop" and health["phase"] == "idle"
        assert "no autopilot heartbeat yet" in health["reasons"]
        assert "/avoidd/pose" not in got  # no pose, no frames
        daemon.send_signal(signal.SIGTERM)
        _, rest = daemon.communicate(timeout=60)
    finally:
        if daemon.poll() is None:
            daemon.kill()
            daemon.wait()
    assert daemon.returncode == 0, rest
    assert re.search(r"live view: \d+ messages, \d+ kB sent", rest), rest


def test_the_perception_process_sends_the_voxels_nearest_its_newest_pose():
    import queue

    from view_testing import map_export

    from avoidd.perception.core import PerceptionCore, PerceptionReport
    from avoidd.perception.pose_ring import PoseSample
    from avoidd.perception.worker import _send_voxels

    config = _view_on()
    core = PerceptionCore.from_config(config)
    export = map_export([(1.05, 0.05, -2.05), (3.05, 0.05, -2.05), (20.05, 0.05, -2.05)])
    report = PerceptionReport(5.0, {}, {}, export)
    out: queue.Queue = queue.Queue()
    _send_voxels(out, core, report, config)
    assert out.empty()  # no pose yet: no place to be near
    core.add_pose(PoseSample(4.9, (4.0, 0.0, -2.0), 0.0, 0.0, 0.0))
    _send_voxels(out, core, report, config)
    sent = out.get_nowait()
    assert sent.t_s == 5.0 and sent.centres.dtype.name == "float32"
    assert [round(float(c[0]), 2) for c in sent.centres] == [3.05, 1.05]  # nearest first


def test_check_config_refuses_the_view_on_without_its_extra(tmp_path, monkeypatch, capsys):
    import importlib.util

    from avoidd.check_config import check_config_main

    path = _config_file(tmp_path, {"port": 8765})
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "foxglove" else real(name, *a))
    assert check_config_main(path) == 2
    err = capsys.readouterr().err
    assert err == (f"{path}: view.enabled: needs the 'view' extra (foxglove-sdk is not "
                   "installed): pip install 'avoidd[view]'\n")
    monkeypatch.setattr(importlib.util, "find_spec", real)
    if real("foxglove") is not None:
        assert check_config_main(path) == 0
