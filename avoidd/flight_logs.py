"""The service's own flight logs: one tlog per flight, from arming to disarming, in one
folder kept under a size cap by deleting the oldest flights first.

Each file is what `avoidd record` writes as mavlink.tlog (both directions, wall-clock
stamps), named by the UTC date and time it started, so a user sends the flight by its date
and Mission Planner, MAVExplorer or mavlogdump open it as it is. Only files with that name
pattern are ever deleted: anything else a user puts in the folder is left alone. The
pruning rule (`prune`) is pure; `FlightLogs` only applies it to what it lists and wrote.
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from avoidd.sensing.recording import BackgroundTlogWriter, TlogFile

__all__ = ["FlightLogs", "flight_log_name", "folder_problem", "is_flight_log", "prune"]

log = logging.getLogger(__name__)

_NAME = re.compile(r"^(\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}Z)(?:\.(\d+))?\.tlog$")
_CHECK_S = 10.0  # how often, while flying, the folder's total is checked against the cap
MB = 1_000_000


def flight_log_name(wall_s: float, taken: Iterable[str] = ()) -> str:
    """`YYYY-MM-DD_HH-MM-SSZ.tlog` (UTC, no colons: the name survives a copy to any disk);
    a second flight in the same second gets `.2`, `.3`..."""
    stem = time.strftime("%Y-%m-%d_%H-%M-%SZ", time.gmtime(wall_s))
    taken = set(taken)
    name, n = f"{stem}.tlog", 1
    while name in taken:
        n += 1
        name = f"{stem}.{n}.tlog"
    return name


def is_flight_log(name: str) -> bool:
    return _NAME.match(name) is not None


def _age_key(name: str) -> tuple[str, int]:
    match = _NAME.match(name)
    assert match is not None
    return match.group(1), int(match.group(2) or 1)


def prune(logs: Iterable[tuple[str, int]], cap_bytes: int, keep: str | None = None) -> list[str]:
    """The flight logs to delete, oldest first, so that those left total at most `cap_bytes`.

    `logs` is (file name, size in bytes) of the folder's files; names that are not flight
    logs neither count nor go. `keep` (the flight being written) counts but never goes, so a
    flight alone over the cap leaves the folder holding only itself."""
    ours = sorted(((n, s) for n, s in logs if is_flight_log(n)), key=lambda e: _age_key(e[0]))
    total = sum(size for _, size in ours)
    doomed = []
    for name, size in ours:
        if total <= cap_bytes:
            break
        if name != keep:
            doomed.append(name)
            total -= size
    return doomed


def folder_problem(folder: str | Path) -> str | None:
    """Why this process could not write flight logs into `folder`, without creating it
    (for check-config); None when it could."""
    path = Path(folder)
    if not path.is_absolute():
        return f"{folder} is not an absolute path (the service's working directory is not yours)"
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is not a folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"{existing} is not writable by this user"
    return None


def _listing(folder: Path) -> dict[str, int]:
    sizes = {}
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.is_file(follow_symlinks=False) and is_flight_log(entry.name):
                sizes[entry.name] = entry.stat(follow_symlinks=False).st_size
    return sizes


class FlightLogs:
    """Fed every chunk the daemon receives and sends with the vehicle's armed state: a tlog
    opens on arming and closes on disarming (or when the daemon stops). The folder is
    listed once, at start-up; after that this object knows every size it changes."""

    def __init__(self, folder: str | Path, cap_bytes: int, clock_to_wall_s: float,
                 own_component_id: int | None = None) -> None:
        """Raises OSError when the folder cannot be created or written."""
        self.folder = Path(folder)
        self.cap_bytes = cap_bytes
        self.clock_to_wall_s = clock_to_wall_s
        self.own_component_id = own_component_id
        self.folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=self.folder):
            pass  # mkdir succeeds on an existing folder we may not write; a file does not
        self._sizes = _listing(self.folder)
        self._name: str | None = None
        self._writer: BackgroundTlogWriter | None = None
        self._next_check_s = 0.0
        self.written: list[Path] = []  # every flight log closed, in order
        self._delete(prune(self._sizes.items(), cap_bytes))

    @classmethod
    def for_daemon(cls, folder: str, max_total_mb: float, clock_to_wall_s: float,
                   own_component_id: int | None = None) -> FlightLogs | None:
        """None, said in one line, when the folder cannot be written: the flight goes on."""
        try:
            return cls(folder, round(max_total_mb * MB), clock_to_wall_s, own_component_id)
        except OSError as err:
            log.warning("recording.folder: cannot write flight logs into %s (%s): flight "
                        "logs are off until avoidd restarts", folder, err.strerror or err)
            return None

    @property
    def flying(self) -> bool:
        return self._name is not None

    def observe(self, data: bytes, now: float, sent: bool, armed: bool) -> None:
        """One chunk received (or sent) at `now` on our clock, with the armed state the
        daemon believes after it."""
        if armed and self._name is None:
            self._start(now)
        if self._writer is not None and data:
            self._writer.add(data, now, sent)
        if self._name is not None and not armed:
            self._finish()
        elif self._writer is not None and now >= self._next_check_s:
            self._next_check_s = now + _CHECK_S
            self._keep_under_cap()

    def close(self) -> None:
        """The daemon stops: the flight being written ends here."""
        if self._name is not None:
            self._finish()

    def _start(self, now: float) -> None:
        name = flight_log_name(now + self.clock_to_wall_s, self._sizes)
        self._name = name
        self._next_check_s = now + _CHECK_S
        try:
            tlog = TlogFile(self.folder / name, self.clock_to_wall_s)
        except OSError as err:
            log.warning("flight log %s not written: %s", self.folder / name, err)
            return
        self._writer = BackgroundTlogWriter(writer=tlog)
        self._sizes[name] = 0
        log.info("flight log %s started", tlog.path)

    def _finish(self) -> None:
        name, writer = self._name, self._writer
        self._name = self._writer = None
        if name is None or writer is None:
            return
        writer.close()
        self._sizes[name] = writer.bytes
        path = self.folder / name
        self.written.append(path)
        log.info("flight log %s: %d messages, %.1f MB", path, writer.messages,
                 writer.bytes / MB)
        self._delete(prune(self._sizes.items(), self.cap_bytes, keep=name))

    def _keep_under_cap(self) -> None:
        assert self._name is not None and self._writer is not None
        self._sizes[self._name] = self._writer.bytes
        self._delete(prune(self._sizes.items(), self.cap_bytes, keep=self._name))
        if self._writer.bytes > self.cap_bytes:
            log.warning("flight log %s reached recording.max_total_mb (%g MB): the rest "
                        "of this flight is not logged", self.folder / self._name,
                        self.cap_bytes / MB)
            self._writer.close()
            self.written.append(self.folder / self._name)
            self._writer = None  # still flying: the next log starts at the next arming

    def _delete(self, names: list[str]) -> None:
        for name in names:
            try:
                (self.folder / name).unlink()
            except FileNotFoundError:
                pass
            except OSError as err:
                log.warning("flight log %s not deleted: %s", self.folder / name, err)
                continue
            self._sizes.pop(name, None)
            log.info("flight log %s deleted: the flight logs are kept under %g MB",
                     self.folder / name, self.cap_bytes / MB)
