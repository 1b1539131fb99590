"""sd_notify over a real AF_UNIX datagram socket standing in for systemd."""

from __future__ import annotations

import logging
import os
import socket
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from avoidd.systemd_notify import Notifier

pytestmark = pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="needs AF_UNIX")


@pytest.fixture
def listener(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    """A bound datagram socket and its NOTIFY_SOCKET value (a path)."""
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(2.0)
    yield sock, path
    sock.close()


@pytest.fixture
def abstract_listener() -> Iterator[tuple[socket.socket, str]]:
    """The same in the Linux abstract namespace (NOTIFY_SOCKET=@name)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the abstract socket namespace is Linux-only")
    name = f"avoidd-test-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(b"\0" + name.encode())
    sock.settimeout(2.0)
    yield sock, "@" + name
    sock.close()


def received(sock: socket.socket) -> bytes:
    return sock.recv(4096)


def nothing_received(sock: socket.socket) -> bool:
    sock.settimeout(0.05)
    try:
        sock.recv(4096)
    except TimeoutError:
        return True
    return False


def watched_env(socket_value: str, usec: str = "5000000") -> dict[str, str]:
    return {"NOTIFY_SOCKET": socket_value, "WATCHDOG_USEC": usec, "WATCHDOG_PID": str(os.getpid())}


@pytest.mark.parametrize("kind", ["listener", "abstract_listener"])
def test_each_message_arrives_exactly(kind: str, request: pytest.FixtureRequest) -> None:
    sock, value = request.getfixturevalue(kind)
    with Notifier.from_env(watched_env(value)) as notifier:
        assert notifier.enabled
        notifier.ready()
        assert received(sock) == b"READY=1"
        notifier.watchdog()
        assert received(sock) == b"WATCHDOG=1"
        notifier.status("following mission, 3 waypoints left")
        assert received(sock) == b"STATUS=following mission, 3 waypoints left"
        notifier.stopping()
        assert received(sock) == b"STOPPING=1"


def test_ready_with_status_is_one_datagram(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    Notifier.from_env({"NOTIFY_SOCKET": path}).ready(status="waiting for the autopilot")
    assert received(sock) == b"READY=1\nSTATUS=waiting for the autopilot"


def test_status_cannot_inject_assignments(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    Notifier.from_env({"NOTIFY_SOCKET": path}).status("a\nREADY=1")
    assert received(sock) == b"STATUS=a READY=1"


def test_watchdog_interval_is_half_of_watchdog_usec(listener: tuple[socket.socket, str]) -> None:
    _, path = listener
    assert Notifier.from_env(watched_env(path, "5000000")).watchdog_interval_s == 2.5


def test_watchdog_without_watchdog_pid_is_ours(listener: tuple[socket.socket, str]) -> None:
    _, path = listener
    notifier = Notifier.from_env({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert notifier.watchdog_interval_s == 1.0


def test_watchdog_pid_of_another_process_disables_the_watchdog(
    listener: tuple[socket.socket, str],
) -> None:
    sock, path = listener
    env = watched_env(path) | {"WATCHDOG_PID": str(os.getpid() + 1)}
    notifier = Notifier.from_env(env)
    assert notifier.watchdog_interval_s is None
    notifier.watchdog()
    assert nothing_received(sock)
    notifier.ready()
    assert received(sock) == b"READY=1"


def test_pid_can_be_given(listener: tuple[socket.socket, str]) -> None:
    _, path = listener
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": "42"}
    assert Notifier.from_env(env, pid=42).watchdog_interval_s == 0.5
    assert Notifier.from_env(env, pid=43).watchdog_interval_s is None


@pytest.mark.parametrize("usec", ["0", "-5", "soon", ""])
def test_bad_watchdog_usec_disables_the_watchdog(
    listener: tuple[socket.socket, str], usec: str
) -> None:
    _, path = listener
    assert Notifier.from_env(watched_env(path, usec)).watchdog_interval_s is None


def test_no_watchdog_usec_means_no_pings(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    notifier = Notifier.from_env({"NOTIFY_SOCKET": path})
    assert notifier.watchdog_interval_s is None
    notifier.watchdog()
    assert nothing_received(sock)


@pytest.mark.parametrize("env", [{}, {"NOTIFY_SOCKET": ""}, {"WATCHDOG_USEC": "5000000"}])
def test_missing_socket_is_a_no_op(env: dict[str, str]) -> None:
    notifier = Notifier.from_env(env)
    assert not notifier.enabled
    assert notifier.watchdog_interval_s is None
    notifier.ready()
    notifier.status("x")
    notifier.watchdog()
    notifier.stopping()
    notifier.close()


def test_relative_socket_value_is_ignored(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        notifier = Notifier.from_env({"NOTIFY_SOCKET": "notify.sock"})
    assert not notifier.enabled
    assert "NOTIFY_SOCKET" in caplog.text


def test_send_error_is_logged_once_and_never_raised(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    notifier = Notifier.from_env(watched_env(str(tmp_path / "nobody-listens")))
    with caplog.at_level(logging.DEBUG, logger="avoidd.systemd_notify"):
        notifier.ready()
        notifier.watchdog()
        notifier.status("still here")
        notifier.stopping()
    warnings = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1
    assert "cannot notify systemd" in warnings[0].getMessage()
    notifier.close()


def test_sending_recovers_after_an_error(tmp_path: Path) -> None:
    path = tmp_path / "late"
    notifier = Notifier.from_env({"NOTIFY_SOCKET": str(path)})
    notifier.ready()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(2.0)
    try:
        notifier.status("up")
        assert received(sock) == b"STATUS=up"
    finally:
        sock.close()
        notifier.close()
