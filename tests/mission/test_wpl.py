"""QGC WPL 110 reading and writing: Mission Planner files load, and errors name the spot."""

from __future__ import annotations

import pytest

from avoidd.mavlink.codec import mavlink
from avoidd.mavlink.mission_items import MissionItem
from avoidd.mission.wpl import WplError, format_wpl, parse_wpl, read_wpl, write_wpl

# As Mission Planner saves it: CRLF line ends, home as item 0 in frame 0 (absolute altitude),
# fixed-point decimals, a DO_CHANGE_SPEED in frame 3 and a DO_JUMP in frame 2.
MISSION_PLANNER_SAMPLE = (
    "QGC WPL 110\r\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t-35.363262\t149.165237\t584.090000\t1\r\n"
    "1\t0\t3\t22\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000"
    "\t10.000000\t1\r\n"
    "2\t0\t3\t16\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36293800\t149.16508500"
    "\t20.000000\t1\r\n"
    "3\t0\t3\t178\t0.00000000\t5.00000000\t-1.00000000\t0.00000000\t0.00000000\t0.00000000"
    "\t0.000000\t1\r\n"
    "4\t0\t3\t16\t2.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36220130\t149.16470090"
    "\t25.500000\t1\r\n"
    "5\t0\t2\t177\t2.00000000\t1.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000"
    "\t0.000000\t1\r\n"
    "6\t0\t3\t20\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t0.00000000"
    "\t0.000000\t1\r\n"
)


def _sample_items() -> list[MissionItem]:
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    return [
        MissionItem(0, mavlink.MAV_FRAME_GLOBAL, 16, x=-353632620, y=1491652370, z=584.09,
                    current=1),
        MissionItem(1, rel, 22, z=10.0),
        MissionItem(2, rel, 16, param1=1.5, x=-353629380, y=1491650850, z=20.0),
        MissionItem(3, rel, 178, param2=5.0, param3=-1.0),
        MissionItem(4, mavlink.MAV_FRAME_MISSION, 177, param1=2.0, param2=3.0, x=7, y=-8),
        MissionItem(5, rel, 16, x=899999999, y=-1799999999, z=0.1, autocontinue=0),
        MissionItem(6, rel, 20),
    ]


def test_mission_planner_sample_loads_with_home_as_item_0() -> None:
    items = parse_wpl(MISSION_PLANNER_SAMPLE, source="mp.waypoints")

    assert [i.seq for i in items] == [0, 1, 2, 3, 4, 5, 6]
    assert [i.command for i in items] == [16, 22, 16, 178, 16, 177, 20]
    home = items[0]
    assert (home.frame, home.current, home.x, home.y) == (0, 1, -353632620, 1491652370)
    assert home.z == pytest.approx(584.09)
    assert items[1].z == 10.0
    assert (items[2].x, items[2].y, items[2].z) == (-353629380, 1491650850, 20.0)
    # Eight decimals in the file are rounded to the nearest degE7.
    assert (items[4].x, items[4].y, items[4].z) == (-353622013, 1491647009, 25.5)
    assert items[4].param1 == 2.0
    assert (items[3].param2, items[3].param3) == (5.0, -1.0)
    assert (items[5].frame, items[5].param1, items[5].param2) == (2, 2.0, 1.0)
    assert all(i.autocontinue == 1 for i in items)
    assert items[2].lat_deg == pytest.approx(-35.362938)


def test_round_trip_through_text_and_file(tmp_path) -> None:
    items = _sample_items()
    assert parse_wpl(format_wpl(items)) == items

    path = tmp_path / "m.waypoints"
    write_wpl(path, items)
    assert read_wpl(path) == items
    text = path.read_text()
    assert text.startswith("QGC WPL 110\n")
    assert text.splitlines()[1].split("\t") == [
        "0", "1", "0", "16", "0.0", "0.0", "0.0", "0.0",
        "-35.3632620", "149.1652370", "584.09", "1",
    ]


def test_mission_planner_sample_round_trips() -> None:
    items = parse_wpl(MISSION_PLANNER_SAMPLE)
    assert parse_wpl(format_wpl(items)) == items


def test_runs_of_spaces_blank_lines_and_bom_are_accepted() -> None:
    text = (
        "\ufeffQGC WPL 110\n0  0 3   16 0 0 0 0  47.5 8.25 30 1\n"
        "\n1 0 3 21 0 0 0 0 47.5 8.25 0 1\n"
    )
    items = parse_wpl(text)
    assert [(i.seq, i.command, i.x, i.y) for i in items] == [
        (0, 16, 475000000, 82500000), (1, 21, 475000000, 82500000),
    ]


def test_header_only_is_an_empty_mission() -> None:
    assert parse_wpl("QGC WPL 110\n") == []
    assert format_wpl([]) == "QGC WPL 110\n"


def _line(seq="0", lat="47.5", lon="8.25", alt="30", frame="3", current="0", command="16"):
    return "\t".join([seq, current, frame, command, "0", "0", "0", "0", lat, lon, alt, "1"])


def _error(*lines: str, header: str = "QGC WPL 110") -> WplError:
    with pytest.raises(WplError) as info:
        parse_wpl("\n".join([header, *lines]) + "\n", source="mission.waypoints")
    return info.value


def test_error_not_a_number_names_file_line_and_field() -> None:
    err = _error(_line("0"), _line("1"), _line("2", lat="abc"))
    assert str(err) == "mission.waypoints:4: field 'lat' = 'abc' is not a number"
    assert (err.source, err.line, err.field) == ("mission.waypoints", 4, "lat")
    assert isinstance(err, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lat": "90.5"}, "field 'lat' = '90.5' is outside -90..90 degrees"),
        ({"lat": "-91"}, "field 'lat' = '-91' is outside -90..90 degrees"),
        ({"lon": "180.0001"}, "field 'lon' = '180.0001' is outside -180..180 degrees"),
        ({"lon": "-200"}, "field 'lon' = '-200' is outside -180..180 degrees"),
        ({"alt": "nan"}, "field 'alt' = 'nan' is not finite"),
        ({"lat": "inf"}, "field 'lat' = 'inf' is not finite"),
        ({"alt": "-Infinity"}, "field 'alt' = '-Infinity' is not finite"),
        ({"frame": "3.0"}, "field 'frame' = '3.0' is not an integer"),
        ({"frame": "256"}, "field 'frame' = '256' is outside 0..255"),
        ({"current": "2"}, "field 'current' = '2' is outside 0..1"),
        ({"command": "x"}, "field 'command' = 'x' is not an integer"),
        ({"frame": "2", "lat": "1.5"},
         "field 'lat' = '1.5' must be a whole number in non-global frame 2"),
        ({"frame": "1", "lat": "0", "lon": "3e10"}, "field 'lon' = '3e10' does not fit in int32"),
    ],
)
def test_bad_field_is_named(kwargs: dict[str, str], message: str) -> None:
    err = _error(_line("0"), _line("1", **kwargs))
    assert str(err) == f"mission.waypoints:3: {message}"
    assert err.line == 3


def test_wrong_field_count() -> None:
    err = _error(_line("0") + "\t1")
    assert str(err) == "mission.waypoints:2: expected 12 fields, got 13"
    err = _error("0\t0\t3\t16")
    assert str(err) == "mission.waypoints:2: expected 12 fields, got 4"


def test_seq_must_be_consecutive_from_zero() -> None:
    err = _error(_line("1"))
    assert str(err) == (
        "mission.waypoints:2: field 'seq' = '1' out of order, expected 0 "
        "(items are numbered consecutively from 0)"
    )
    err = _error(_line("0"), _line("1"), _line("3"))
    assert (err.line, err.field) == (4, "seq")
    assert "expected 2" in str(err)


@pytest.mark.parametrize("header", ["QGC WPL 120", "", "0\t1\t0\t16", "QGC WPL"])
def test_bad_header(header: str) -> None:
    err = _error(_line("0"), header=header)
    assert err.line == 1
    assert str(err).startswith(f"mission.waypoints:1: bad header {header!r}")


def test_empty_text_is_a_bad_header() -> None:
    with pytest.raises(WplError, match=r"^<wpl>:1: bad header ''"):
        parse_wpl("")


def test_read_wpl_names_the_path(tmp_path) -> None:
    path = tmp_path / "mission.waypoints"
    path.write_text("QGC WPL 110\n" + _line("0", lon="abc") + "\n")
    with pytest.raises(WplError, match=rf"^{path}:2: field 'lon' = 'abc' is not a number$"):
        read_wpl(path)


def test_format_refuses_misnumbered_or_non_finite_items() -> None:
    with pytest.raises(ValueError, match="seq 0, 1, 2"):
        format_wpl([MissionItem(1, 3, 16)])
    with pytest.raises(ValueError, match="non-finite"):
        format_wpl([MissionItem(0, 3, 16, z=float("nan"))])
