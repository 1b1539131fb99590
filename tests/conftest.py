"""Tests that run daemons, simulators or cameras against the wall clock are marked
`realtime`: `.ci/run` runs them on their own after the rest, which runs two at a time, so
that CPU contention never stretches a real-time deadline into a failure."""

from __future__ import annotations

from pathlib import Path

import pytest

REALTIME = {
    "test_demo.py", "test_e2e_udp.py", "test_daemon.py", "test_perception_live.py",
    "test_perception_worker.py", "test_camera_server.py", "test_sim_server.py",
    "test_mavproxy_wp_load.py", "test_perception_replay.py", "test_kill9.py",
    "test_install.py", "test_tlog_both_ways.py", "test_shared_link.py",
}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if Path(str(item.fspath)).name in REALTIME:
            item.add_marker(pytest.mark.realtime)
