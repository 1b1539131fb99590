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
