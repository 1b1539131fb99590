"""Configuration: defaults, the shipped file, and an error naming the key for every mistake."""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from avoidd.check_config import check_config_main
from avoidd.config import (
    Config,
    ConfigError,
    GuidanceConfig,
    LinkConfig,
    config_from_mapping,
    default_config,
    load_config,
)

SHIPPED = Path(__file__).resolve().parent.parent / "config.yaml"
SECTIONS = {f.name: f.default_factory for f in dataclasses.fields(Config)}


def error_of(data: Any) -> str:
    with pytest.raises(ConfigError) as info:
        config_from_mapping(data, "config.yaml")
    return str(info.value)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def numeric_settings() -> list[tuple[str, str, dataclasses.Field[Any]]]:
    return [
        (section, f.name, f)
        for section, cls in SECTIONS.items()
        for f in dataclasses.fields(cls)  # type: ignore[arg-type]
        if f.metadata["rule"].min is not None
    ]


# --- defaults and the shipped file -------------------------------------------------------


def test_defaults_fly_the_simulator_demo() -> None:
    config = default_config()
    assert config == Config()
    assert config.link.url == "udpin:127.0.0.1:14551"
    assert config.link.endpoint.kind == "udpin"
    assert config.link.component_id == 196
    assert config.mission.start_on_auto is False
    assert config.guidance.setpoint_rate_hz == 20.0
    assert config.planning.planner == "informed_rrt_star"
    assert config.logging.level == "info"


def test_config_is_frozen() -> None:
    config = default_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.guidance.setpoint_rate_hz = 50.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.link = LinkConfig()  # type: ignore[misc]


def test_shipped_config_equals_the_defaults() -> None:
    assert load_config(SHIPPED) == default_config()


def test_shipped_config_lists_every_key() -> None:
    raw = yaml.safe_load(SHIPPED.read_text(encoding="utf-8"))
    assert list(raw) == list(SECTIONS)
    for section, cls in SECTIONS.items():
        assert list(raw[section]) == [f.name for f in dataclasses.fields(cls)], section  # type: ignore[arg-type]


def test_shipped_config_comments_every_key() -> None:
    lines = SHIPPED.read_text(encoding="utf-8").splitlines()
    for number, line in enumerate(lines):
        if re.match(r"^  [a-z_]+:", line):
            previous = lines[number - 1].strip()
            assert previous.startswith("#"), f"line {number + 1} ({line.strip()}) has no comment"


def test_every_setting_declares_its_rule() -> None:
    for cls in SECTIONS.values():
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            rule = f.metadata["rule"]
            assert rule.doc
            if f.type in ("int", "float"):
                assert rule.min is not None and rule.max is not None, f.name


# --- missing keys and type coercion ------------------------------------------------------


def test_missing_keys_and_sections_take_defaults() -> None:
    config = config_from_mapping({"guidance": {"setpoint_rate_hz": 50}})
    assert config.guidance.setpoint_rate_hz == 50.0
    assert config.guidance.cruise_speed_m_s == 3.0
    assert config.link == LinkConfig()


def test_empty_section_takes_defaults(tmp_path: Path) -> None:
    path = write(tmp_path, "link:\n  # url: udpin:0.0.0.0:14550\nmission: {}\n")
    assert load_config(path) == default_config()


def test_int_is_accepted_for_a_float_and_becomes_one() -> None:
    config = config_from_mapping({"link": {"pose_rate_hz": 50}})
    assert config.link.pose_rate_hz == 50.0
    assert type(config.link.pose_rate_hz) is float


def test_bool_is_not_an_int() -> None:
    assert error_of({"link": {"system_id": True}}) == (
        "config.yaml: link.system_id: expected an integer, got true"
    )


def test_bool_is_not_a_float() -> None:
    assert error_of({"guidance": {"max_speed_m_s": False}}) == (
        "config.yaml: guidance.max_speed_m_s: expected a number, got false"
    )


def test_float_is_not_an_int() -> None:
    assert error_of({"link": {"command_retries": 2.5}}) == (
        "config.yaml: link.command_retries: expected an integer, got 2.5"
    )


def test_int_is_not_a_bool() -> None:
    assert error_of({"mission": {"start_on_auto": 1}}) == (
        "config.yaml: mission.start_on_auto: expected true or false, got 1"
    )


# --- every kind of error names the key ---------------------------------------------------


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"guidance": {"setpoint_rate_hz": 500}},
            "config.yaml: guidance.setpoint_rate_hz: 500 is out of range (1 to 100)",
        ),
        (
            {"mission": {"item_timeout_s": 0.01}},
            "config.yaml: mission.item_timeout_s: 0.01 is out of range (0.05 to 10)",
        ),
        (
            {"link": {"component_id": 0}},
            "config.yaml: link.component_id: 0 is out of range (1 to 255)",
        ),
        (
            {"mission": {"start_on_auto": "yes please"}},
            "config.yaml: mission.start_on_auto: expected true or false, got 'yes please'",
        ),
        (
            {"guidance": {"cruise_speed_m_s": "fast"}},
            "config.yaml: guidance.cruise_speed_m_s: expected a number, got 'fast'",
        ),
        (
            {"guidance": {"max_accel_m_s2": None}},
            "config.yaml: guidance.max_accel_m_s2: expected a number, got null",
        ),
        (
            {"link": {"heartbeat_timeout_s": float("inf")}},
            "config.yaml: link.heartbeat_timeout_s: expected a finite number, got inf",
        ),
        (
            {"link": {"url": 14550}},
            "config.yaml: link.url: expected a string, got 14550",
        ),
        (
            {"link": {"command_retries": [1, 2]}},
            "config.yaml: link.command_retries: expected an integer, got a list",
        ),
        (
            {"planning": {"planner": "astar"}},
            "config.yaml: planning.planner: 'astar' is not allowed (did you mean 'bit_star'? "
            "choose one of: informed_rrt_star, rrt_connect, aorrtc, bit_star, straight_line)",
        ),
        (
            {"logging": {"level": "INFO"}},
            "config.yaml: logging.level: 'INFO' is not allowed "
            "(did you mean 'info'? choose one of: debug, info, warning, error)",
        ),
        (
            {"guidance": {"cruise_speed_m_s": 10, "max_speed_m_s": 8}},
            "config.yaml: guidance.cruise_speed_m_s: 10 exceeds guidance.max_speed_m_s (8)",
        ),
        (
            {"link": "udpin:127.0.0.1:14551"},
            "config.yaml: link: expected a mapping of settings, got 'udpin:127.0.0.1:14551'",
        ),
    ],
)
def test_error_names_the_key_and_what_is_allowed(data: dict[str, Any], message: str) -> None:
    assert error_of(data) == message


@pytest.mark.parametrize(("data", "message"), [
    ({"planning": {"min_altitude_m": 50, "max_altitude_m": 10}},
     "planning.min_altitude_m: 50 is not below planning.max_altitude_m (10)"),
    ({"perception": {"min_depth_m": 3, "max_depth_m": 3}},
     "perception.min_depth_m: 3 is not below perception.max_depth_m (3)"),
])
def test_every_min_is_below_its_max(data: dict[str, Any], message: str) -> None:
    assert error_of(data) == f"config.yaml: {message}"


@pytest.mark.parametrize("kind", ["device", "fifo", "directory", "huge"])
def test_a_config_that_is_no_regular_small_file_is_one_line(kind: str, tmp_path) -> None:
    path = {"device": Path("/dev/zero"), "fifo": tmp_path / "fifo", "directory": tmp_path,
            "huge": tmp_path / "huge.yaml"}[kind]
    if kind == "fifo":
        os.mkfifo(path)  # opening it for reading would wait for a writer for ever
    if kind == "huge":
        path.write_text("# padding\n" * 120_000)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert ("not a regular file" in str(err.value)) != (kind == "huge")
    assert ("byte limit" in str(err.value)) == (kind == "huge")


def test_bad_link_url_names_the_key_and_the_reason() -> None:
    message = error_of({"link": {"url": "/dev/ttyTHS1:12345"}})
    assert message.startswith("config.yaml: link.url: ")
    assert "12345 is not a standard baud rate" in message


@pytest.mark.parametrize(("section", "key", "f"), numeric_settings())
def test_range_bounds_come_from_the_declaration(
    section: str, key: str, f: dataclasses.Field[Any]
) -> None:
    rule = f.metadata["rule"]
    is_int = f.type == "int"
    for inside in (rule.min, rule.max):
        value = int(inside) if is_int else inside
        overrides = {key: value}
        if section == "guidance" and key == "cruise_speed_m_s":
            overrides["max_speed_m_s"] = 30.0
        if section == "guidance" and key == "max_speed_m_s" and value < 3.0:
            overrides["cruise_speed_m_s"] = value
        partner = next((g for g in dataclasses.fields(type(getattr(default_config(), section)))
                        if g.metadata["rule"].below == key), None)
        if rule.below is not None:  # a min at its bound: its max at the max's top
            fields = dataclasses.fields(type(getattr(default_config(), section)))
            top = next(g for g in fields if g.name == rule.below).metadata["rule"].max
            overrides[rule.below] = top
        if partner is not None:  # a max at its bound: its min below it
            overrides[partner.name] = partner.metadata["rule"].min
        config_from_mapping({section: overrides})
    step = 1 if is_int else 1e-6
    for outside in (rule.min - step, rule.max + step):
        message = error_of({section: {key: outside}})
        assert message.startswith(f"config.yaml: {section}.{key}: ")
        assert "is out of range" in message


# --- unknown keys and sections -----------------------------------------------------------


def test_unknown_key_is_named_with_a_suggestion() -> None:
    assert error_of({"link": {"urll": "udpin:127.0.0.1:14551"}}) == (
        "config.yaml: link.urll: unknown key (did you mean link.url?)"
    )


def test_key_in_the_wrong_section_points_to_the_right_one() -> None:
    assert error_of({"mission": {"setpoint_rate_hz": 20}}) == (
        "config.yaml: mission.setpoint_rate_hz: unknown key "
        "(did you mean guidance.setpoint_rate_hz?)"
    )


def test_unknown_key_without_a_close_match_lists_the_allowed_keys() -> None:
    message = error_of({"logging": {"zzz": 1}})
    assert message == "config.yaml: logging.zzz: unknown key (allowed keys: level)"


def test_unknown_section_is_named_with_a_suggestion() -> None:
    assert error_of({"guidence": {}}) == (
        "config.yaml: guidence: unknown section (did you mean guidance?)"
    )


def test_unknown_section_without_a_close_match_lists_the_sections() -> None:
    assert error_of({"telemetry": {}}) == (
        "config.yaml: telemetry: unknown section "
        "(allowed sections: link, mission, guidance, camera, perception, map, planning, "
        "safety, backstop, recording, gcs, view, logging)"
    )


def test_setting_at_top_level_points_to_its_section() -> None:
    assert error_of({"url": "udpin:127.0.0.1:14551"}) == (
        "config.yaml: url: unknown section (did you mean link.url?)"
    )


# --- the document itself -----------------------------------------------------------------


def test_default_source_name() -> None:
    with pytest.raises(ConfigError, match=r"^<config>: link\.urll: unknown key"):
        config_from_mapping({"link": {"urll": 1}})


def test_error_keeps_its_parts() -> None:
    with pytest.raises(ConfigError) as info:
        config_from_mapping({"link": {"system_id": 256}}, "x.yaml")
    assert (info.value.source, info.value.key) == ("x.yaml", "link.system_id")
    assert info.value.problem == "256 is out of range (0 to 255)"


@pytest.mark.parametrize("text", ["", "\n", "# only a comment\n", "---\n"])
def test_empty_document_is_an_error(tmp_path: Path, text: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match="document is empty"):
        load_config(path)


@pytest.mark.parametrize(("text", "got"), [("- link\n", "a list"), ("hello\n", "'hello'")])
def test_non_mapping_document_is_an_error(tmp_path: Path, text: str, got: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == (
        f"{path}: expected a mapping of sections "
        f"(link, mission, guidance, camera, perception, map, planning, safety, backstop, "
        f"recording, gcs, view, logging), got {got}"
    )


def test_invalid_yaml_reports_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, "link:\n  url: udpin:127.0.0.1:14551\n   component_id: 196\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith(f"{path}: line 3, column 16: invalid YAML: ")


def test_unclosed_bracket_reports_a_line(tmp_path: Path) -> None:
    path = write(tmp_path, "guidance:\n  setpoint_rate_hz: [20\nlogging: {}\n")
    with pytest.raises(ConfigError, match=r": line \d+, column \d+: invalid YAML: "):
        load_config(path)


def test_duplicate_key_is_an_error_naming_both_lines(tmp_path: Path) -> None:
    path = write(tmp_path, "guidance:\n  max_speed_m_s: 8\n  max_speed_m_s: 30\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == (
        f"{path}: line 3, column 3: invalid YAML: duplicate key 'max_speed_m_s' (first at line 2)"
    )


def test_yaml_merge_keys_are_not_duplicates(tmp_path: Path) -> None:
    path = write(
        tmp_path, "link:\n  <<: {pose_rate_hz: 50, attitude_rate_hz: 40}\n  pose_rate_hz: 60\n"
    )
    link = load_config(path).link
    assert (link.pose_rate_hz, link.attitude_rate_hz) == (60.0, 40.0)


def test_errors_from_a_file_name_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, "guidance:\n  setpoint_rate_hz: 500\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == (f"{path}: guidance.setpoint_rate_hz: 500 is out of range (1 to 100)")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read: No such file or directory"):
        load_config(tmp_path / "absent.yaml")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "config.yaml"
    path.write_bytes(b"link:\n  url: \xff\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(path)


def test_a_full_file_round_trips(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "link:\n  url: /dev/ttyTHS1:921600\n  system_id: 1\n"
        "mission:\n  start_on_auto: true\n"
        "guidance:\n  cruise_speed_m_s: 5\n  max_speed_m_s: 10\n"
        "logging:\n  level: debug\n",
    )
    config = load_config(path)
    assert config.link.endpoint.device == "/dev/ttyTHS1"
    assert config.link.endpoint.baud == 921600
    assert config.link.system_id == 1
    assert config.mission.start_on_auto is True
    assert config.guidance.cruise_speed_m_s == 5.0
    assert config.logging.level == "debug"


# --- constructing sections in code is validated the same way -----------------------------


def test_replace_is_validated() -> None:
    guidance = default_config().guidance
    assert dataclasses.replace(guidance, setpoint_rate_hz=50).setpoint_rate_hz == 50.0
    with pytest.raises(ConfigError, match=r"^guidance\.setpoint_rate_hz: 500 is out of range"):
        dataclasses.replace(guidance, setpoint_rate_hz=500)
    with pytest.raises(ConfigError, match=r"^guidance\.max_speed_m_s: expected a number"):
        GuidanceConfig(max_speed_m_s="8")  # type: ignore[arg-type]


# --- avoidd check-config -----------------------------------------------------------------


def test_check_config_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert check_config_main(SHIPPED) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0] == f"OK: {SHIPPED}"
    assert all(line.startswith("  note: ") for line in lines[2:])  # what it cannot check
    assert "udpin:127.0.0.1:14551" in lines[1]
    assert "informed_rrt_star" in lines[1]
    assert all(line.startswith("warning: ") for line in err.splitlines())  # test_service_config


def test_check_config_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "link:\n  urll: udpin:127.0.0.1:14551\n")
    assert check_config_main(path) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"{path}: link.urll: unknown key (did you mean link.url?)\n"


def test_check_config_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert check_config_main(str(tmp_path / "absent.yaml")) == 2
    assert "cannot read" in capsys.readouterr().err


def test_perception_sizes_take_only_their_allowed_values() -> None:
    assert error_of({"perception": {"median_ksize": 4}}) == (
        "config.yaml: perception.median_ksize: 4 is not allowed (choose one of: 0, 3, 5)")
    assert error_of({"perception": {"decimation": 3}}) == (
        "config.yaml: perception.decimation: 3 is not allowed (choose one of: 1, 2, 4)")
    assert error_of({"camera": {"source": "realsense"}}).startswith(
        "config.yaml: camera.source: 'realsense' is not allowed")


def test_guidance_target_is_one_of_two_and_its_gain_is_bounded() -> None:
    assert default_config().guidance.target == "position_velocity"  # today's stream
    assert default_config().guidance.velocity_gain == 1.0
    chosen = config_from_mapping({"guidance": {"target": "velocity", "velocity_gain": 2}})
    assert (chosen.guidance.target, chosen.guidance.velocity_gain) == ("velocity", 2.0)
    assert error_of({"guidance": {"target": "Velocity"}}) == (
        "config.yaml: guidance.target: 'Velocity' is not allowed (did you mean 'velocity'? "
        "choose one of: position_velocity, velocity)")
    assert error_of({"guidance": {"target": "position"}}).startswith(
        "config.yaml: guidance.target: 'position' is not allowed")
    assert error_of({"guidance": {"target": 1}}) == (
        "config.yaml: guidance.target: expected a string, got 1")
    assert error_of({"guidance": {"velocity_gain": 5}}) == (
        "config.yaml: guidance.velocity_gain: 5 is out of range (0.2 to 3)")
    assert error_of({"guidance": {"velocity_gain": 0.1}}).startswith(
        "config.yaml: guidance.velocity_gain: 0.1 is out of range")


def test_the_sequencer_gets_the_guidance_target() -> None:
    from avoidd.settings_from_config import sequencer_settings

    config = config_from_mapping({"guidance": {"target": "velocity", "velocity_gain": 0.5}})
    settings = sequencer_settings(config)
    assert (settings.target, settings.velocity_gain) == ("velocity", 0.5)
    assert sequencer_settings(default_config()).target == "position_velocity"
