"""The small error hierarchy every avoidd module raises from."""

from __future__ import annotations


class AvoiddError(Exception):
    """Base of every error avoidd raises on purpose."""


class LinkError(AvoiddError):
    """The MAVLink link could not be opened or broke. `permanent`: retrying cannot help (a
    host that does not resolve, an address not on this machine): start-up exits 2."""

    def __init__(self, message: str, permanent: bool = False) -> None:
        super().__init__(message)
        self.permanent = permanent


class ChildError(AvoiddError):
    """A child process (perception) died: the daemon exits non-zero once the vehicle is
    disarmed, and systemd restarts it."""


class ViewError(AvoiddError):
    """The live view cannot start (its port is taken, its MCAP file cannot be written):
    start-up exits 2, as for a bad config."""
