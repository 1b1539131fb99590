"""link.url parsing: the accepted mavutil-like forms and the mistakes operators make."""

from __future__ import annotations

import pytest

from avoidd.mavlink.link_url import DEFAULT_SERIAL_BAUD, LinkUrl, parse_link_url

GOOD = [
    ("/dev/ttyTHS1:921600", LinkUrl("serial", device="/dev/ttyTHS1", baud=921600)),
    ("serial:/dev/ttyACM0:115200", LinkUrl("serial", device="/dev/ttyACM0", baud=115200)),
    ("serial:/dev/ttyACM0", LinkUrl("serial", device="/dev/ttyACM0", baud=DEFAULT_SERIAL_BAUD)),
    ("/dev/ttyUSB0:3000000", LinkUrl("serial", device="/dev/ttyUSB0", baud=3000000)),
    ("/dev/ttyUSB0:9600", LinkUrl("serial", device="/dev/ttyUSB0", baud=9600)),
    (
        "serial:/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0-port0",
        LinkUrl(
            "serial",
            device="/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0-port0",
            baud=DEFAULT_SERIAL_BAUD,
        ),
    ),
    ("udpin:127.0.0.1:14551", LinkUrl("udpin", host="127.0.0.1", port=14551)),
    ("udpin:0.0.0.0:14550", LinkUrl("udpin", host="0.0.0.0", port=14550)),
    ("udp:0.0.0.0:14550", LinkUrl("udpin", host="0.0.0.0", port=14550)),
    ("udpout:192.168.1.10:14550", LinkUrl("udpout", host="192.168.1.10", port=14550)),
    ("tcp:127.0.0.1:5760", LinkUrl("tcp", host="127.0.0.1", port=5760)),
    ("tcp:localhost:5760", LinkUrl("tcp", host="localhost", port=5760)),
    ("tcpin:0.0.0.0:5760", LinkUrl("tcpin", host="0.0.0.0", port=5760)),
    ("udpout:[::1]:14550", LinkUrl("udpout", host="::1", port=14550)),
    ("  UDPIN:127.0.0.1:1  ", LinkUrl("udpin", host="127.0.0.1", port=1)),
    ("tcp:gcs.example.org:65535", LinkUrl("tcp", host="gcs.example.org", port=65535)),
]


@pytest.mark.parametrize(("text", "expected"), GOOD)
def test_good_urls_parse(text: str, expected: LinkUrl) -> None:
    assert parse_link_url(text) == expected


BAD = [
    ("", "empty"),
    ("   ", "empty"),
    ("/dev/ttyTHS1", "needs its baud rate"),
    ("/dev/ttyTHS1:", "baud rate after ':' is missing"),
    ("/dev/ttyTHS1:921601", "921601 is not a standard baud rate"),
    ("/dev/ttyTHS1:4800", "4800 is not a standard baud rate"),
    ("/dev/ttyTHS1:4000000", "4000000 is not a standard baud rate"),
    ("serial:/dev/ttyACM0:12345", "12345 is not a standard baud rate"),
    ("serial:ttyACM0", "serial:/dev/DEVICE"),
    ("/dev/:57600", "incomplete"),
    ("udpp:127.0.0.1:14550", "did you mean udp"),
    ("http://localhost:14550", "unknown link type 'http'"),
    ("127.0.0.1:14550", "unknown link type '127.0.0.1'"),
    ("udpin:127.0.0.1", "expected HOST:PORT"),
    ("udpin:14550", "expected HOST:PORT"),
    ("udpin::14550", "host is missing"),
    ("udpin:127.0.0.1:0", "not a number from 1 to 65535"),
    ("udpin:127.0.0.1:65536", "not a number from 1 to 65535"),
    ("udpin:127.0.0.1:-1", "not a number from 1 to 65535"),
    ("udpin:127.0.0.1:port", "not a number from 1 to 65535"),
    ("tcp:300.1.1.1:5760", "not a valid IPv4 address"),
    ("tcp:bad_host:5760", "not a valid host name"),
    ("udpout:::1:14550", "IPv6"),
    ("udpout:[::g]:14550", "not an IPv6 address"),
    ("udpout:[::1]14550", "[IPV6-ADDRESS]:PORT"),
    ("tcp", "unknown link type"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_urls_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_link_url(text)
    assert message in str(info.value)


def test_unicode_digits_are_not_a_port() -> None:
    with pytest.raises(ValueError):
        parse_link_url("udpin:127.0.0.1:１４５５０")


@pytest.mark.parametrize("text", [text for text, _ in GOOD])
def test_canonical_text_parses_back_to_the_same_link(text: str) -> None:
    link = parse_link_url(text)
    assert parse_link_url(str(link)) == link


def test_roles() -> None:
    assert parse_link_url("udp:0.0.0.0:14550").listens
    assert parse_link_url("tcpin:0.0.0.0:5760").listens
    assert not parse_link_url("tcp:127.0.0.1:5760").listens
    assert parse_link_url("/dev/ttyTHS1:921600").is_serial
