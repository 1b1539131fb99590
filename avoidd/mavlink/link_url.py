"""Parse the `link.url` setting: which serial port or socket carries MAVLink to the autopilot.

The forms follow pymavlink's `mavutil` connection strings so that operators can paste what
they already use with MAVProxy, but the parse is strict: a typo stops start-up with a message
instead of becoming a connection that silently never receives anything.
"""

from __future__ import annotations

import difflib
import ipaddress
import re
from dataclasses import dataclass
from typing import Literal

LinkKind = Literal["serial", "udpin", "udpout", "tcp", "tcpin"]

# Linux termios rates (B9600..B3000000); anything else is almost always a typo.
STANDARD_BAUD_RATES: tuple[int, ...] = (
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1000000,
    1152000,
    1500000,
    2000000,
    2500000,
    3000000,
)
DEFAULT_SERIAL_BAUD = 57600

# `udp:` is an alias of `udpin:` (listen), as in mavutil.
_NETWORK_SCHEMES: dict[str, LinkKind] = {
    "udpin": "udpin",
    "udpout": "udpout",
    "udp": "udpin",
    "tcp": "tcp",
    "tcpin": "tcpin",
}
_ALL_SCHEMES = ("serial", *_NETWORK_SCHEMES)
_FORMS = (
    "/dev/DEVICE:BAUD, serial:/dev/DEVICE[:BAUD], udpin:HOST:PORT, udpout:HOST:PORT, "
    "udp:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT"
)
_DIGITS = re.compile(r"[0-9]+")
_HOSTNAME = re.compile(
    r"^(?=.{1,253}$)[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
    r"(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)


@dataclass(frozen=True)
class LinkUrl:
    """A parsed link: `device`/`baud` are set for serial, `host`/`port` for the socket kinds.

    `udpin`/`tcpin` listen on host:port; `udpout`/`tcp` send or connect to host:port.
    Fields that do not apply to the kind are "" or 0.
    """

    kind: LinkKind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def is_serial(self) -> bool:
        return self.kind == "serial"

    @property
    def listens(self) -> bool:
        """True when we wait for the autopilot to talk first (udpin, tcpin)."""
        return self.kind in ("udpin", "tcpin")

    def __str__(self) -> str:
        """Canonical text; for the socket kinds this is also a valid mavutil string."""
        if self.kind == "serial":
            return f"serial:{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.kind}:{host}:{self.port}"


def parse_link_url(text: str) -> LinkUrl:
    """Parse a link URL; raise ValueError saying what is wrong and which forms are accepted."""
    if not isinstance(text, str):
        raise ValueError(f"a link URL must be a string, got {type(text).__name__}")
    url = text.strip()
    if not url:
        raise ValueError(f"the link URL is empty (expected {_FORMS})")
    if url.startswith("/"):
        device, baud = _split_baud(url)
        if baud is None:
            raise ValueError(
                f"{url!r}: a bare serial device needs its baud rate, e.g. {url}:921600 "
                f"(or write serial:{url} for the default {DEFAULT_SERIAL_BAUD})"
            )
        return LinkUrl(kind="serial", device=device, baud=baud)
    scheme, sep, rest = url.partition(":")
    scheme = scheme.lower()
    if not sep or scheme not in _ALL_SCHEMES:
        hint = difflib.get_close_matches(scheme, _ALL_SCHEMES, n=1)
        did_you_mean = f" (did you mean {hint[0]}:?)" if hint else ""
        raise ValueError(f"{url!r}: unknown link type {scheme!r}{did_you_mean}; expected {_FORMS}")
    if scheme == "serial":
        if not rest.startswith("/"):
            raise ValueError(
                f"{url!r}: expected serial:/dev/DEVICE[:BAUD], e.g. serial:/dev/ttyACM0:115200"
            )
        device, baud = _split_baud(rest)
        return LinkUrl(kind="serial", device=device, baud=baud or DEFAULT_SERIAL_BAUD)
    host, port = _split_host_port(url, rest)
    return LinkUrl(kind=_NETWORK_SCHEMES[scheme], host=host, port=port)


def _split_baud(path: str) -> tuple[str, int | None]:
    """Split `/dev/x:BAUD`; a last `:` segment that is not all digits belongs to the path
    (udev by-path names contain colons)."""
    device, sep, tail = path.rpartition(":")
    if not sep or not _DIGITS.fullmatch(tail):
        if path.endswith(":"):
            raise ValueError(f"{path!r}: the baud rate after ':' is missing")
        return path, None
    if device in ("", "/") or device.endswith("/"):
        raise ValueError(f"{path!r}: the serial device path is incomplete")
    baud = int(tail)
    if baud not in STANDARD_BAUD_RATES:
        rates = ", ".join(str(rate) for rate in STANDARD_BAUD_RATES)
        raise ValueError(f"{path!r}: {baud} is not a standard baud rate ({rates})")
    return device, baud


def _split_host_port(url: str, rest: str) -> tuple[str, int]:
    """Split `HOST:PORT` or `[IPv6]:PORT`."""
    if rest.startswith("["):
        host, sep, port_text = rest[1:].partition("]:")
        if not sep:
            raise ValueError(f"{url!r}: expected [IPV6-ADDRESS]:PORT")
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise ValueError(f"{url!r}: {host!r} is not an IPv6 address") from None
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise ValueError(f"{url!r}: expected HOST:PORT after the link type")
        if not host:
            raise ValueError(
                f"{url!r}: the host is missing (use 0.0.0.0 to listen on all interfaces)"
            )
        if not _HOSTNAME.match(host):
            raise ValueError(
                f"{url!r}: {host!r} is not a valid host name or IPv4 address "
                "(write IPv6 addresses as [ADDRESS])"
            )
        if re.fullmatch(r"[0-9.]+", host):
            try:
                ipaddress.IPv4Address(host)
            except ValueError:
                raise ValueError(f"{url!r}: {host!r} is not a valid IPv4 address") from None
    if not _DIGITS.fullmatch(port_text) or not 1 <= int(port_text) <= 65535:
        raise ValueError(f"{url!r}: port {port_text!r} is not a number from 1 to 65535")
    return host, int(port_text)
