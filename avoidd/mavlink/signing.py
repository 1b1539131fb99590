"""MAVLink 2 signing: the key file, and the settings the codec signs and checks with.

The key is 32 secret bytes shared by everything on the link that is trusted: the autopilot
(ArduPilot keeps it in its storage; Mission Planner sets it over USB), the ground station and
us. The key file holds it in one of three forms:

- one line of text that is 64 hex digits: the key itself;
- any other one line of text: a passphrase, hashed with SHA-256 into the key, exactly as
  Mission Planner's "Add" (MAVLink signing setup) and MAVProxy's `signing setup` do, so the
  same passphrase gives the same key everywhere;
- exactly 32 bytes that are not text: the raw key.

A trailing newline is ignored. The file must be private to its owner (mode 600 or 400): a key
others can read is a key others can fly with.
"""

from __future__ import annotations

import hashlib
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

from avoidd.errors import AvoiddError

KEY_LEN = 32
SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01 00:00:00 UTC: signing timestamps count from it
TICKS_PER_S = 100_000  # the signing timestamp counts 10 microsecond ticks
_MAX_FILE_BYTES = 4096
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


class KeyFileError(AvoiddError):
    """The key file cannot be used; the message says why, without the path."""


@dataclass(frozen=True)
class SigningSettings:
    """How one codec signs what it sends and checks what it receives.

    `start_timestamp` is the signing timestamp at the session's first `now`; the session
    advances it with its own monotonic `now`, so logic never reads the wall clock. It should
    be near real time because a receiver refuses a new stream more than a minute behind its
    own timestamp; a late one is caught up by the first signed message received, as
    pymavlink and ArduPilot both raise their timestamp to the newest they have verified.
    """

    key: bytes = field(repr=False)
    accept_unsigned: bool
    link_id: int = 0
    start_timestamp: int = 0

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LEN:
            raise ValueError(f"a signing key is {KEY_LEN} bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"link_id must be 0..255, got {self.link_id}")
        if self.start_timestamp < 0:
            raise ValueError(f"start_timestamp must be >= 0, got {self.start_timestamp}")


def passphrase_key(passphrase: str) -> bytes:
    """The key Mission Planner and MAVProxy derive from a passphrase: SHA-256 of its UTF-8."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def timestamp_of(unix_s: float) -> int:
    """A wall-clock time as a signing timestamp (10 us ticks since 2015), never negative."""
    return max(0, int((unix_s - SIGNING_EPOCH_S) * TICKS_PER_S))


def parse_key(data: bytes) -> bytes:
    """The key in a key file's bytes (see the module docstring for the three forms)."""
    text = _as_line(data)
    if text is not None:
        key = bytes.fromhex(text) if _HEX_KEY.fullmatch(text) else passphrase_key(text)
    elif len(data) == KEY_LEN:
        key = data
    else:
        raise KeyFileError(
            f"{len(data)} bytes that are not one line of text: expected 64 hex digits, "
            f"a passphrase, or exactly {KEY_LEN} raw bytes")
    if key == bytes(KEY_LEN):
        raise KeyFileError("the key is all zeros, which ArduPilot reads as signing off")
    return key


def _as_line(data: bytes) -> str | None:
    """`data` as one non-empty line of text without its newline, or None if it is not one."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    text = text.removesuffix("\n").removesuffix("\r")
    if not text or _CONTROL.search(text):
        return None
    return text


def check_private(path: str | Path) -> None:
    """Refuse a key file that is not a regular file, or that group or others may access."""
    try:
        mode = os.stat(path).st_mode
    except OSError as err:
        raise KeyFileError(f"cannot read: {err.strerror or err}") from err
    _check_mode(mode)


def _check_mode(mode: int) -> None:
    if not stat.S_ISREG(mode):
        raise KeyFileError("not a regular file")
    if mode & 0o077:
        raise KeyFileError(
            f"mode {stat.S_IMODE(mode):04o} gives group or others access; the key must be "
            "private to its owner (chmod 600)")


def read_key_file(path: str | Path) -> bytes:
    """Read and check the key file: private to its owner, and holding a usable key.

    The mode is checked on the opened file, so it is the file that is read (and opening
    does not block on a FIFO)."""
    try:
        with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC), "rb") as f:
            _check_mode(os.fstat(f.fileno()).st_mode)
            data = f.read(_MAX_FILE_BYTES + 1)
    except OSError as err:
        raise KeyFileError(f"cannot read: {err.strerror or err}") from err
    if len(data) > _MAX_FILE_BYTES:
        raise KeyFileError(f"larger than {_MAX_FILE_BYTES} bytes: not a key file")
    if not data:
        raise KeyFileError("empty")
    return parse_key(data)
