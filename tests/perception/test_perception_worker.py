"""The perception process's life: it must end with the daemon, however the daemon ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.realtime


def test_the_perception_worker_exits_when_the_daemon_is_killed(tmp_path):
    """kill -9 of the daemon must not leave its perception process running forever."""
    code = (
        "import dataclasses, time\n"
        "from avoidd.clock import Clock\n"
        "from avoidd.config import default_config\n"
        "from avoidd.perception.worker import PerceptionProcess\n"
        "c = default_config()\n"
        f"c = dataclasses.replace(c, camera=dataclasses.replace(c.camera, "
        f"sim_socket={str(tmp_path / 'none.sock')!r}))\n"
        "p = PerceptionProcess(c, Clock())\n"
        "p.start()\n"
        "print(p._proc.pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    child_pid = int(parent.stdout.readline())
    time.sleep(1.0)
    parent.send_signal(signal.SIGKILL)
    parent.wait(5)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(child_pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(child_pid, signal.SIGKILL)
    raise AssertionError("the perception worker outlived its daemon")
