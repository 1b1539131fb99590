"""Child processes for the tests and benches that wire the daemon, simulators and a ground
station together as separate programs: their output is read by a thread, so a caller can wait
for a line without a pipe ever filling up and stalling the child."""

from __future__ import annotations

import os
import subprocess
import threading
import time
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
