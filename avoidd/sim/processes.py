"""Child processes for the tests and benches that wire the daemon, simulators and a ground
station together as separate programs: their output is read by a thread, so a caller can wait
for a line without a pipe ever filling up and stalling the child; and the UDP peer such a
test or bench plays itself (a ground station, a tap on MAVProxy's output)."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path


class Process:
    """A child process whose output lines are collected by a thread, for waiting on text."""

    def __init__(self, name: str, argv: list[str], stdin: bool = False,
                 cwd: Path | None = None, env: dict[str, str] | None = None,
                 log: Path | None = None) -> None:
        self.name = name
        self.lines: list[str] = []
        self._log = log.open("w") if log is not None else None  # written as lines come
        home = {"HOME": str(cwd)} if cwd is not None else {}
        merged = dict(os.environ, PYTHONUNBUFFERED="1", **home, **(env or {}))
        self.proc = subprocess.Popen(
            argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=merged, cwd=cwd)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            if self._log is not None:
                self._log.write(line)
                self._log.flush()
        if self._log is not None:
            self._log.close()

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, text: str, timeout_s: float, start: int = 0) -> int:
        """Index of the first line from `start` containing `text`."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for i in range(start, len(self.lines)):
                if text in self.lines[i]:
                    return i
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        tail = "\n".join(self.lines[-30:])
        raise AssertionError(f"{self.name}: no {text!r} within {timeout_s} s; last lines:\n{tail}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(3)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class UdpPeer:
    """A UDP socket on 127.0.0.1 served by a thread: each datagram goes to `receive(data,
    now)`, and after each datagram or `timeout_s` of none, `poll(now)` gives the datagrams to
    send back to whoever sent last (it is not asked before anyone has). Both run under
    `lock`, which the caller takes to read or change what they work on."""

    def __init__(self, receive: Callable[[bytes, float], None],
                 poll: Callable[[float], list[bytes]], port: int = 0,
                 timeout_s: float = 0.05) -> None:
        self._receive, self._poll = receive, poll
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(timeout_s)
        self.port = self.sock.getsockname()[1]
        self.lock = threading.Lock()
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        peer = None
        while self._running:
            try:
                data, peer = self.sock.recvfrom(65536)
            except (TimeoutError, BlockingIOError):
                data = b""
            except OSError:  # closed
                return
            now = time.monotonic()
            with self.lock:
                if data:
                    self._receive(data, now)
                out = self._poll(now) if peer is not None else []
            for datagram in out:
                with contextlib.suppress(OSError):
                    self.sock.sendto(datagram, peer)

    def close(self, timeout_s: float = 2.0) -> None:
        self._running = False
        self._thread.join(timeout_s)
        self.sock.close()
