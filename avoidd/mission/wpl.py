"""QGC WPL 110 mission files, the plain-text format Mission Planner and MAVProxy save and load.

Format (one item a line after the header): seq, current, frame, command, param1..param4,
lat (deg), lon (deg), alt (m), autocontinue, separated by tabs. Item 0 is home in files saved
by Mission Planner. Errors name the file, line and field so a pilot can fix the file by hand.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from avoidd.mavlink.mission_items import GLOBAL_FRAMES, MissionItem

HEADER = "QGC WPL 110"
FIELDS = (
    "seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
    "lat", "lon", "alt", "autocontinue",
)
_INT_RANGES = {
    "seq": (0, 65535),
    "current": (0, 1),
    "frame": (0, 255),
    "command": (0, 65535),
    "autocontinue": (0, 1),
}


_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


class WplError(ValueError):
    """A malformed WPL file; the message reads `source:line: what is wrong`."""

    def __init__(self, source: str, line: int, message: str, field: str | None = None) -> None:
        super().__init__(f"{source}:{line}: {message}")
        self.source = source
        self.line = line
        self.field = field


def read_wpl(path: str | PathLike[str]) -> list[MissionItem]:
    """Load a QGC WPL 110 file (a leading UTF-8 byte-order mark is accepted)."""
    text = Path(path).read_text(encoding="utf-8-sig")
    return parse_wpl(text, source=str(path))


def parse_wpl(text: str, source: str = "<wpl>") -> list[MissionItem]:
    """Parse WPL text into mission items; lat/lon become degE7 integers in global frames."""
    lines = text.removeprefix("\ufeff").splitlines()
    header = lines[0].strip() if lines else ""
    if header != HEADER:
        raise WplError(source, 1, f"bad header {header!r}, expected {HEADER!r}")
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        if raw.strip():
            items.append(_parse_line(raw, source, lineno, expected_seq=len(items)))
    return items


def format_wpl(items: Sequence[MissionItem]) -> str:
    """WPL text for `items`, which must be numbered 0, 1, 2... (as the file format requires)."""
    lines = [HEADER]
    for index, item in enumerate(items):
        if item.seq != index:
            raise ValueError(f"item {index} has seq {item.seq}; WPL needs seq 0, 1, 2...")
        floats = (item.param1, item.param2, item.param3, item.param4, item.z)
        if not all(math.isfinite(v) for v in floats):
            raise ValueError(f"item {index} has a non-finite parameter: {item}")
        _check_writable(index, item)
        if item.frame in GLOBAL_FRAMES:
            lat, lon = _degE7_text(item.x), _degE7_text(item.y)
        else:
            lat, lon = str(item.x), str(item.y)
        fields = (
            str(item.seq), str(item.current), str(item.frame), str(item.command),
            *(repr(float(v)) for v in floats[:4]), lat, lon, repr(float(item.z)),
            str(item.autocontinue),
        )
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def write_wpl(path: str | PathLike[str], items: Sequence[MissionItem]) -> None:
    Path(path).write_text(format_wpl(items), encoding="utf-8")


def _check_writable(index: int, item: MissionItem) -> None:
    """Refuse what `parse_wpl` would refuse, so that every file written can be read back."""
    for name, (low, high) in _INT_RANGES.items():
        if not low <= getattr(item, name) <= high:
            raise ValueError(f"item {index}: {name} {getattr(item, name)} is outside "
                             f"{low}..{high}")
    if item.frame in GLOBAL_FRAMES:
        limits = (("latitude", item.x, -90 * 10**7, 90 * 10**7),
                  ("longitude", item.y, -180 * 10**7, 180 * 10**7))
    else:
        limits = (("x", item.x, _INT32_MIN, _INT32_MAX), ("y", item.y, _INT32_MIN, _INT32_MAX))
    for name, value, low, high in limits:
        if not isinstance(value, int):
            raise ValueError(f"item {index}: {name} {value} is not a whole number")
        if not low <= value <= high:
            raise ValueError(f"item {index}: {name} {value} is outside {low}..{high}"
                             f"{' (degE7)' if item.frame in GLOBAL_FRAMES else ''}")


def _degE7_text(value: int) -> str:
    """Exact decimal degrees of a degE7 integer (no float rounding on the way out)."""
    sign = "-" if value < 0 else ""
    whole, frac = divmod(abs(value), 10**7)
    return f"{sign}{whole}.{frac:07d}"


def _parse_line(raw: str, source: str, lineno: int, expected_seq: int) -> MissionItem:
    parts = raw.split()
    if len(parts) != len(FIELDS):
        raise WplError(source, lineno, f"expected {len(FIELDS)} fields, got {len(parts)}")
    text = dict(zip(FIELDS, parts, strict=True))

    ints = {name: _int_field(source, lineno, name, text[name]) for name in _INT_RANGES}
    floats = {
        name: _float_field(source, lineno, name, text[name])
        for name in ("param1", "param2", "param3", "param4", "lat", "lon", "alt")
    }
    if ints["seq"] != expected_seq:
        raise WplError(
            source, lineno,
            f"field 'seq' = {text['seq']!r} out of order, expected {expected_seq} "
            "(items are numbered consecutively from 0)",
            field="seq",
        )

    frame = ints["frame"]
    if frame in GLOBAL_FRAMES:
        _check_range(source, lineno, "lat", text["lat"], floats["lat"], 90.0)
        _check_range(source, lineno, "lon", text["lon"], floats["lon"], 180.0)
        x, y = round(floats["lat"] * 1e7), round(floats["lon"] * 1e7)
    else:
        x = _whole(source, lineno, "lat", text["lat"], floats["lat"], frame)
        y = _whole(source, lineno, "lon", text["lon"], floats["lon"], frame)

    return MissionItem(
        seq=ints["seq"], frame=frame, command=ints["command"],
        param1=floats["param1"], param2=floats["param2"],
        param3=floats["param3"], param4=floats["param4"],
        x=x, y=y, z=floats["alt"], current=ints["current"],
        autocontinue=ints["autocontinue"],
    )


def _int_field(source: str, lineno: int, name: str, value: str) -> int:
    try:
        number = int(value)
    except ValueError:
        raise WplError(
            source, lineno, f"field {name!r} = {value!r} is not an integer", field=name
        ) from None
    low, high = _INT_RANGES[name]
    if not low <= number <= high:
        raise WplError(
            source, lineno, f"field {name!r} = {value!r} is outside {low}..{high}", field=name
        )
    return number


def _float_field(source: str, lineno: int, name: str, value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise WplError(
            source, lineno, f"field {name!r} = {value!r} is not a number", field=name
        ) from None
    if not math.isfinite(number):
        raise WplError(source, lineno, f"field {name!r} = {value!r} is not finite", field=name)
    return number


def _check_range(
    source: str, lineno: int, name: str, text: str, value: float, limit: float
) -> None:
    if not -limit <= value <= limit:
        raise WplError(
            source, lineno,
            f"field {name!r} = {text!r} is outside -{limit:g}..{limit:g} degrees", field=name,
        )


def _whole(source: str, lineno: int, name: str, text: str, value: float, frame: int) -> int:
    """Outside global frames MissionItem keeps x/y as integers, so refuse to round silently."""
    if value != int(value):
        raise WplError(
            source, lineno,
            f"field {name!r} = {text!r} must be a whole number in non-global frame {frame}",
            field=name,
        )
    if not _INT32_MIN <= value <= _INT32_MAX:
        # MAVLink: MISSION_ITEM_INT x/y are int32.
        raise WplError(
            source, lineno, f"field {name!r} = {text!r} does not fit in int32", field=name
        )
    return int(value)
