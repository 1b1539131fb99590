"""Property tests of the config loader: any document gives a Config or a ConfigError that
names the offending key, never another exception (a crash at start-up tells the operator
nothing), and nothing invalid (NaN, inf, a bool for a number) ever gets through."""

from __future__ import annotations

import dataclasses
import math
import string
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from avoidd.config import Config, ConfigError, config_from_mapping, load_config

SECTIONS: dict[str, type] = {f.name: f.default_factory for f in dataclasses.fields(Config)}
FIELDS = {name: {f.name: f for f in dataclasses.fields(cls)} for name, cls in SECTIONS.items()}
TYPES = {name: typing.get_type_hints(cls) for name, cls in SECTIONS.items()}
INT_LIST = tuple[int, ...]

# Examples per test: the folder must stay well under 30 s on one core.
FAST = settings(max_examples=150, deadline=None)

HUGE = st.one_of(st.just(10**400), st.just(-(10**400)),
                 st.integers(min_value=2**63, max_value=2**2000))
FLOATS = st.floats(allow_nan=True, allow_infinity=True)
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(), HUGE, FLOATS,
                    st.text(max_size=20), st.sampled_from(["nan", ".inf", "1e999", "", "yes"]))
WILD = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6)


def plausible(section: str, key: str) -> st.SearchStrategy[Any]:
    """Values near the field's rule: in range, at its edges, just outside, or its choices,
    so the search reaches both acceptance and every rejection branch."""
    f = FIELDS[section][key]
    rule, tp = f.metadata["rule"], TYPES[section][key]
    if rule.choices:
        return st.sampled_from(rule.choices + tuple(c.upper() for c in rule.choices))
    if tp is bool:
        return st.booleans()
    if tp is str:
        return st.just(f.default)
    if tp == INT_LIST:
        return st.lists(st.integers(-1, 256), max_size=3)
    lo = -1e6 if rule.min is None else rule.min
    hi = 1e6 if rule.max is None else rule.max
    if tp is int:
        return st.integers(min_value=math.floor(lo) - 2, max_value=math.ceil(hi) + 2)
    span = max(hi - lo, 1.0)
    return st.one_of(st.floats(min_value=lo - span, max_value=hi + span),
                     st.sampled_from([lo, hi]), st.integers(min_value=int(lo), max_value=int(hi)))


@st.composite
def documents(draw: st.DrawFn) -> dict[Any, Any]:
    """A mapping of known and unknown sections holding known and unknown keys."""
    doc: dict[Any, Any] = {}
    for section in draw(st.lists(st.sampled_from(sorted(SECTIONS)), max_size=4, unique=True)):
        body: Any
        if draw(st.integers(0, 9)) == 0:
            body = draw(WILD)
        else:
            body = {}
            for key in draw(st.lists(st.sampled_from(sorted(FIELDS[section])), max_size=4,
                                     unique=True)):
                body[key] = draw(st.one_of(plausible(section, key), plausible(section, key),
                                           WILD))
            if draw(st.integers(0, 9)) == 0:
                body[draw(st.text(string.ascii_lowercase + "_", min_size=1, max_size=12))] = 1
        doc[section] = body
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.one_of(st.text(max_size=8), st.integers(-(2**64), 2**64), st.none()))] = \
            draw(WILD)
    return doc


def valid(section: str, key: str, value: Any) -> bool:
    """The part of the rules that needs no knowledge of `check` functions."""
    tp, rule = TYPES[section][key], FIELDS[section][key].metadata["rule"]
    if tp is bool:
        return isinstance(value, bool)
    if tp == INT_LIST:
        return isinstance(value, (list, tuple)) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in value)
    if tp is str:
        return isinstance(value, str) and (rule.choices is None or value in rule.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if tp is int and not isinstance(value, int):
        return False
    if isinstance(value, float) and not math.isfinite(value):
        return False
    low_ok = rule.min is None or value >= rule.min
    return low_ok and (rule.max is None or value <= rule.max)


def as_held(section: str, key: str, value: Any) -> Any:
    """`value` as the frozen config holds it: a float for a number, a tuple for a list."""
    tp = TYPES[section][key]
    if tp == INT_LIST:
        return tuple(value)
    return tp(value)


def check_outcome(doc: Any, make: Any) -> None:
    """Either a Config that holds exactly what the document said (all of it valid) or a
    ConfigError naming a section or key that the document wrote."""
    try:
        config = make()
    except ConfigError as err:
        assert str(err)
        if not isinstance(doc, dict) or not doc:
            return  # the whole document is wrong: no key to name
        assert err.key is not None, err
        if "unknown section" in err.problem:
            assert err.key in {str(k) for k in doc}, err
            return
        section, _, key = err.key.partition(".")
        assert section in doc, err
        body = doc.get(section)
        if key and isinstance(body, dict):
            rule = FIELDS[section][key].metadata["rule"] if key in FIELDS[section] else None
            # A pair out of order is named by the key that holds the rule; the sibling it
            # must not exceed, or stay below, may be the one the document wrote.
            siblings = {rule.at_most, rule.below} - {None} if rule else set()
            assert key in {str(k) for k in body} or siblings & set(body), err
        return
    assert isinstance(config, Config)
    assert isinstance(doc, dict)
    for section, body in doc.items():
        if body is None:
            continue
        for key, value in body.items():
            assert valid(section, key, value), f"{section}.{key} = {value!r} was accepted"
            got = getattr(getattr(config, section), key)
            assert got == as_held(section, key, value)


@FAST
@given(documents())
def test_any_mapping_gives_a_config_or_an_error_naming_the_key(doc: dict[Any, Any]) -> None:
    check_outcome(doc, lambda: config_from_mapping(doc, "fuzz.yaml"))


@FAST
@given(st.data())
def test_every_number_setting_rejects_nan_inf_and_bools(data: st.DataObject) -> None:
    """`nan < min` is False: a NaN must be caught before the range check, in every field."""
    section = data.draw(st.sampled_from(sorted(SECTIONS)))
    numeric = sorted(k for k, tp in TYPES[section].items() if tp in (int, float))
    if not numeric:
        return
    key = data.draw(st.sampled_from(numeric))
    bad = data.draw(st.sampled_from([math.nan, math.inf, -math.inf, True, False, "1", None,
                                     [1], {"a": 1}, 10**400]))
    with pytest.raises(ConfigError) as info:
        config_from_mapping({section: {key: bad}})
    assert info.value.key == f"{section}.{key}"
    with pytest.raises(ConfigError) as info:
        dataclasses.replace(getattr(Config(), section), **{key: bad})
    assert info.value.key == f"{section}.{key}"


@FAST
@given(st.data())
def test_replace_validates_like_the_file(data: st.DataObject) -> None:
    section = data.draw(st.sampled_from(sorted(SECTIONS)))
    key = data.draw(st.sampled_from(sorted(FIELDS[section])))
    value = data.draw(st.one_of(plausible(section, key), WILD))
    base = getattr(Config(), section)
    try:
        replaced = dataclasses.replace(base, **{key: value})
    except ConfigError as err:
        assert err.key is not None and err.key.startswith(f"{section}.")
        return
    assert valid(section, key, value), f"{section}.{key} = {value!r} was accepted"
    assert getattr(replaced, key) == as_held(section, key, value)


def dump(doc: Any) -> str:
    """The document as an operator could have written it."""
    return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False)


FRAGMENTS = st.sampled_from([
    "link:", "  url: ", "udpin:127.0.0.1:14551", "\n", "  ", "camera:", "  width: ", "640",
    ".nan", ".inf", "-.inf", "[", "]", "{", "}", ":", "- ", "&a ", "*a", "<<: ", "!!int ",
    "!!bool ", "!!timestamp ", "2001-02-30", "!!python/object:os.system", "'", '"', "#", "\t",
    "0b" + "1" * 400, "9" * 4400, "---\n", "%YAML 1.1\n", "? ", "\x00", "\ufeff", "~",
])


@pytest.fixture(scope="module")
def config_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One file, rewritten by every example (module scope: Hypothesis reruns the test body,
    not the fixture)."""
    return tmp_path_factory.mktemp("fuzz_config") / "config.yaml"


def check_file(path: Path) -> None:
    try:
        config = load_config(path)
    except ConfigError as err:
        assert err.source == str(path) and str(err).startswith(str(path))
        return
    assert isinstance(config, Config)


@FAST
@given(doc=documents())
def test_yaml_of_any_mapping_loads_or_names_the_key(config_file: Path,
                                                    doc: dict[Any, Any]) -> None:
    try:
        text = dump(doc)
    except (yaml.YAMLError, ValueError):
        return  # not representable as YAML: nothing to load
    config_file.write_text(text, encoding="utf-8")
    check_file(config_file)


@FAST
@given(text=st.one_of(st.lists(FRAGMENTS, max_size=12).map("".join), st.text(max_size=200)))
def test_any_text_gives_a_config_or_a_config_error(config_file: Path, text: str) -> None:
    config_file.write_bytes(text.encode("utf-8", "surrogatepass"))
    check_file(config_file)


@FAST
@given(data=st.binary(max_size=300))
def test_any_bytes_give_a_config_or_a_config_error(config_file: Path, data: bytes) -> None:
    config_file.write_bytes(data)
    check_file(config_file)


# --- regressions found by the properties above ------------------------------------------


def test_huge_int_for_a_float_setting_is_a_config_error() -> None:
    """math.isfinite(10**400) raises OverflowError: it escaped as a crash."""
    with pytest.raises(ConfigError, match=r"link\.heartbeat_timeout_s: .*too large"):
        config_from_mapping({"link": {"heartbeat_timeout_s": 10**400}})


def test_integer_beyond_str_digits_limit_is_shown_not_crashed() -> None:
    """str() of an int with more than 4300 digits raises ValueError on Python >= 3.11."""
    with pytest.raises(ConfigError, match=r"system_id: an integer of 5000 digits is out of"):
        config_from_mapping({"link": {"system_id": 10**4999}})
    with pytest.raises(ConfigError, match="unknown section"):
        config_from_mapping({10**4999: {}})


def test_float_for_an_int_setting_is_shown_as_written() -> None:
    """'expected an integer, got 5' for 5.0 contradicted itself."""
    with pytest.raises(ConfigError, match=r"expected an integer, got 5\.0"):
        config_from_mapping({"link": {"command_retries": 5.0}})


@pytest.mark.parametrize("text", [
    "link: 2001-02-30\n",  # datetime.date raises ValueError
    "link: !!bool maybe\n",  # PyYAML raises KeyError
    "link: !!int 0x\n",  # int() raises ValueError
    f"link:\n  system_id: {'9' * 5000}\n",  # int() beyond the str digits limit
    "link: " + "[" * 3000 + "]" * 3000 + "\n",  # RecursionError in the composer
    "link: !!timestamp\n",  # PyYAML raises AttributeError
])
def test_text_pyyaml_cannot_build_is_a_config_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "config.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(path)
