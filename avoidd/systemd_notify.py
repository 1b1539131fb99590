"""sd_notify(3) without libsystemd: readiness, status and watchdog pings to systemd.

The protocol is one AF_UNIX datagram of newline-separated `KEY=value` assignments sent to
$NOTIFY_SOCKET, so a dependency is not worth it. Notification must never take the daemon
down: outside systemd every call is a no-op, and a failed send is logged, not raised.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping
from types import TracebackType

log = logging.getLogger(__name__)


class Notifier:
    """Talks to the service manager that started us, if any (see sd_notify(3))."""

    def __init__(self, address: str | bytes | None, watchdog_usec: int | None = None) -> None:
        """`address`: a socket path, or bytes starting with NUL for the abstract namespace;
        None disables notification. `watchdog_usec`: the WatchdogSec= systemd gave us."""
        self._address = address
        self._watchdog_usec = watchdog_usec if address is not None else None
        self._sock: socket.socket | None = None
        self._failing = False

    @classmethod
    def from_env(cls, env: Mapping[str, str] = os.environ, pid: int | None = None) -> Notifier:
        """Read $NOTIFY_SOCKET, $WATCHDOG_USEC and $WATCHDOG_PID as sd_notify and
        sd_watchdog_enabled do; `pid` defaults to ours."""
        raw = env.get("NOTIFY_SOCKET", "")
        address: str | bytes | None
        if raw.startswith("@"):
            address = b"\0" + os.fsencode(raw[1:])
        elif raw.startswith("/"):
            address = raw
        else:
            if raw:
                log.warning("ignoring NOTIFY_SOCKET=%r: not a path or @abstract name", raw)
            address = None
        return cls(address, _watchdog_usec(env, os.getpid() if pid is None else pid))

    @property
    def enabled(self) -> bool:
        """True when a service manager is listening (we run under Type=notify)."""
        return self._address is not None

    @property
    def watchdog_interval_s(self) -> float | None:
        """How often to call `watchdog()`: half of WatchdogSec=, as sd_watchdog_enabled(3)
        recommends; None when systemd does not watch us."""
        if self._watchdog_usec is None:
            return None
        return self._watchdog_usec / 2e6

    def ready(self, status: str | None = None) -> None:
        """Start-up finished: systemd now reports the unit active and starts dependants."""
        self._send("READY=1", status)

    def stopping(self, status: str | None = None) -> None:
        """Shutdown has begun (the vehicle is being put in a safe state)."""
        self._send("STOPPING=1", status)

    def status(self, text: str) -> None:
        """One line shown by `systemctl status`."""
        self._send(None, text)

    def watchdog(self) -> None:
        """Tell systemd we are alive; only when it watches us, so pings cost nothing otherwise."""
        if self._watchdog_usec is not None:
            self._send("WATCHDOG=1", None)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> Notifier:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _send(self, assignment: str | None, status: str | None) -> None:
        if self._address is None:
            return
        lines = [assignment] if assignment else []
        if status is not None:
            # A newline would start a new assignment; STATUS= is a single line.
            lines.append("STATUS=" + " ".join(status.splitlines()))
        payload = "\n".join(lines).encode("utf-8", "replace")
        try:
            if self._sock is None:
                # Non-blocking: a full socket buffer drops a ping instead of stalling the loop.
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
                self._sock.setblocking(False)
            self._sock.sendto(payload, self._address)
        except OSError as err:
            if not self._failing:
                log.warning("cannot notify systemd at %r: %s", self._address, err)
            else:
                log.debug("cannot notify systemd at %r: %s", self._address, err)
            self._failing = True
        else:
            if self._failing:
                log.info("notifying systemd works again")
            self._failing = False


def _watchdog_usec(env: Mapping[str, str], pid: int) -> int | None:
    """WATCHDOG_USEC when it is meant for `pid` (WATCHDOG_PID absent or equal to it)."""
    usec_text = env.get("WATCHDOG_USEC")
    if not usec_text:
        return None
    pid_text = env.get("WATCHDOG_PID")
    if pid_text:
        try:
            if int(pid_text) != pid:
                return None
        except ValueError:
            log.warning("ignoring the watchdog: WATCHDOG_PID=%r is not a number", pid_text)
            return None
    try:
        usec = int(usec_text)
    except ValueError:
        usec = 0
    if usec <= 0:
        log.warning("ignoring the watchdog: WATCHDOG_USEC=%r is not a positive number", usec_text)
        return None
    return usec
