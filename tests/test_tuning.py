"""avoidd.tuning, avoidd.params_file and the loader's reading of gcs.params_file: which
values a GCS may set and when, checked by the config's own rules, kept, and read back."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from avoidd.check_config import check_config_main
from avoidd.config import ConfigError, default_config, load_config
from avoidd.params_file import keep
from avoidd.tuning import TUNABLES, by_name, decide_set, value_of

CRUISE, BUDGET, MARGIN = (by_name(n) for n in ("AVD_CRUISE_SPD", "AVD_MAP_BUDGET",
                                                "AVD_MARGIN"))


def test_the_parameters_are_the_config_settings_at_their_defaults():
    config = default_config()
    assert [(t.name, value_of(config, t)) for t in TUNABLES] == [
        ("AVD_CRUISE_SPD", config.guidance.cruise_speed_m_s),
        ("AVD_MAP_BUDGET", config.guidance.map_budget_m),
        ("AVD_MARGIN", config.planning.margin_m)]
    assert by_name("AVD_NOPE") is None


@pytest.mark.parametrize(("tunable", "value", "armed", "result", "text"), [
    (CRUISE, 2.0, False, 2.0, "AVD_CRUISE_SPD set to 2 (guidance.cruise_speed_m_s)"),
    (CRUISE, 5.0, True, 5.0, "AVD_CRUISE_SPD set to 5 (guidance.cruise_speed_m_s)"),
    # The config's own words: its range, and its cross-check against the hard limit.
    (CRUISE, 25.0, False, None,
     "AVD_CRUISE_SPD refused: guidance.cruise_speed_m_s: 25 is out of range (0.1 to 20)"),
    (CRUISE, 9.0, False, None,
     "AVD_CRUISE_SPD refused: guidance.cruise_speed_m_s: 9 exceeds guidance.max_speed_m_s (8)"),
    (CRUISE, math.nan, False, None,
     "AVD_CRUISE_SPD refused: guidance.cruise_speed_m_s: expected a finite number, got nan"),
    (BUDGET, 1.0, True, 1.0, "AVD_MAP_BUDGET set to 1 (guidance.map_budget_m)"),
    (BUDGET, 2.0, True, None, "AVD_MAP_BUDGET refused: only lowered while armed (more "
     "would fly further blind on late maps)"),
    (BUDGET, 2.0, False, 2.0, "AVD_MAP_BUDGET set to 2 (guidance.map_budget_m)"),
    (MARGIN, 0.05, True, None,
     "AVD_MARGIN refused: not while armed (the planner is rebuilt with it)"),
    (MARGIN, 0.15000000596046448, False, 0.15, "AVD_MARGIN set to 0.15 (planning.margin_m)"),
    (MARGIN, -0.1, False, None,
     "AVD_MARGIN refused: planning.margin_m: -0.1 is out of range (0 to 1)"),
])
def test_a_set_is_checked_as_the_config_is(tunable, value, armed, result, text):
    config = default_config()
    outcome = decide_set(config, tunable, value, armed)
    assert outcome.text == text
    if result is None:
        assert outcome.config is None and outcome.value == value_of(config, tunable)
    else:
        assert outcome.value == result and value_of(outcome.config, tunable) == result
        others = [t for t in TUNABLES if t is not tunable]
        assert all(value_of(outcome.config, t) == value_of(config, t) for t in others)


def _config_file(tmp_path: Path, params: Path) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(f"guidance:\n  cruise_speed_m_s: 4.0\ngcs:\n  params_file: \"{params}\"\n")
    return path


def test_kept_values_are_read_back_over_the_config_file(tmp_path):
    params = tmp_path / "state" / "params.yaml"
    params.parent.mkdir()
    config_path = _config_file(tmp_path, params)
    assert load_config(config_path).guidance.cruise_speed_m_s == 4.0  # no file yet
    keep(params, "guidance.cruise_speed_m_s", 2.5)
    keep(params, "planning.margin_m", 0.2)
    keep(params, "guidance.cruise_speed_m_s", 3.5)  # set again: replaces
    config = load_config(config_path)
    assert (config.guidance.cruise_speed_m_s, config.planning.margin_m) == (3.5, 0.2)
    assert list(params.parent.iterdir()) == [params]  # no temporary file left


@pytest.mark.parametrize(("text", "error"), [
    ("guidance:\n  max_speed_m_s: 30\n", "guidance.max_speed_m_s: not a setting the GCS may "
     "change (those are: guidance.cruise_speed_m_s, guidance.map_budget_m, "
     "planning.margin_m)"),
    ("guidance:\n  cruise_speed_m_s: 50\n",
     "guidance.cruise_speed_m_s: 50 is out of range (0.1 to 20)"),
    ("- 1\n", "expected a mapping of sections, got a list"),
])
def test_a_bad_kept_file_is_refused_naming_it(tmp_path, text, error):
    params = tmp_path / "params.yaml"
    params.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(_config_file(tmp_path, params))
    assert str(info.value) == f"{params}: {error}"


def test_an_empty_kept_file_changes_nothing(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("")
    assert load_config(_config_file(tmp_path, params)).guidance.cruise_speed_m_s == 4.0


def test_keep_refuses_a_file_that_is_not_sections(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("just text\n")
    with pytest.raises(ValueError, match="not a mapping of sections"):
        keep(params, "planning.margin_m", 0.2)
    assert params.read_text() == "just text\n"


def test_no_params_file_reads_none(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("gcs:\n  params_file: \"\"\n")
    assert load_config(path) == dataclasses.replace(
        default_config(), gcs=dataclasses.replace(default_config().gcs, params_file=""))


def test_check_config_names_a_bad_kept_file_as_itself(tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_text("planning:\n  margin_m: 3\n")
    assert check_config_main(_config_file(tmp_path, params)) == 2
    assert capsys.readouterr().err.strip() == (
        f"{params}: planning.margin_m: 3 is out of range (0 to 1)")
