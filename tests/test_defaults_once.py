"""Every default is declared once, in the config tree (avoidd/config.py).

Two checks, since a second default hides in two ways:
- by name: a dataclass field or a function parameter anywhere in the runtime package whose
  name is a config setting's and whose literal default is that setting's default (read from
  the source with `ast`);
- by use: a field of a settings object that avoidd.settings_from_config fills from the config
  (found by changing each setting in turn and seeing which fields follow), whatever it is
  called, must have no default of its own, as that default is one nobody chose in config.yaml
  and would drift from it.

The simulator (avoidd/sim/) is left out: it is the world the daemon flies in, and its camera,
vehicle and scenarios have values of their own. Classes still owing their defaults are named
in OWED with the reason; the test fails when one no longer needs to be there.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import typing
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from avoidd import config as config_module
from avoidd import settings_from_config
from avoidd.config import Config, default_config

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "avoidd"
SKIPPED = ("config.py", "sim/")
# Classes whose defaults stay for now, by module:class, with why.
OWED = {
    "avoidd.mission.settings:SequencerSettings": "the sequencer tests build them bare",
    "avoidd.planning.replanner:ReplanSettings": "replanner.py is being changed meanwhile",
    "avoidd.guidance.path_follower:FollowerLimits": "guidance/ is being changed meanwhile",
}


# --- by name ------------------------------------------------------------------------------


def config_leaves(config: Config) -> dict[str, list[tuple[str, Any]]]:
    """Setting name -> (section.name, default) for every section that has it."""
    leaves: dict[str, list[tuple[str, Any]]] = {}
    for section in dataclasses.fields(config):
        values = getattr(config, section.name)
        for leaf in dataclasses.fields(values):
            leaves.setdefault(leaf.name, []).append(
                (f"{section.name}.{leaf.name}", getattr(values, leaf.name)))
    return leaves


def _literal(node: ast.expr | None) -> tuple[bool, Any]:
    if node is None:
        return False, None
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "field"):
        node = next((k.value for k in node.keywords if k.arg == "default"), None)
        if node is None:
            return False, None
    try:
        return True, ast.literal_eval(node)
    except ValueError:
        return False, None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=0, abs_tol=1e-12)
    return type(a) is type(b) and a == b


def _defaults(tree: ast.AST) -> Iterator[tuple[str, str, ast.expr, int]]:
    """(where, name, default, line) of class-level fields and function parameters."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                        and stmt.value is not None):
                    yield f"{node.name}.{stmt.target.id}", stmt.target.id, stmt.value, \
                        stmt.lineno
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args
            positional = args.posonlyargs + args.args
            pairs = list(zip(positional[len(positional) - len(args.defaults):], args.defaults))
            pairs += [(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults) if d is not None]
            for arg, default in pairs:
                yield f"{node.name}({arg.arg})", arg.arg, default, node.lineno


def defaults_declared_again(package_dir: Path, leaves: dict[str, list[tuple[str, Any]]],
                            skipped: Iterable[str] = ()) -> list[str]:
    """`path:line where = value (also section.name)` for each literal default that repeats
    a same-named config setting's default."""
    found = []
    for path in sorted(package_dir.rglob("*.py")):
        relative = path.relative_to(package_dir).as_posix()
        if any(relative == s or relative.startswith(s) for s in skipped):
            continue
        for where, name, node, line in _defaults(ast.parse(path.read_text())):
            known, value = _literal(node)
            for key, default in leaves.get(name, ()) if known else ():
                if _same(value, default):
                    found.append(f"{relative}:{line} {where} = {value!r} (also {key})")
    return found


def _owed_class(entry: str) -> bool:
    """Whether a finding lies in a class OWED lists (`path:line Class.field = ...`)."""
    relative, where = entry.split(":", 1)[0], entry.split(" ", 2)[1]
    module = "avoidd." + relative.removesuffix(".py").replace("/", ".")
    return f"{module}:{where.split('.')[0]}" in OWED


def test_no_setting_default_is_declared_a_second_time_by_name():
    found = defaults_declared_again(PACKAGE_DIR, config_leaves(default_config()), SKIPPED)
    found = [entry for entry in found if not _owed_class(entry)]
    assert not found, "declared again (the config tree holds them):\n" + "\n".join(found)


def test_a_repeated_default_is_found_in_fields_and_parameters(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "link.py").write_text(
        "from dataclasses import dataclass, field\n"
        "@dataclass\n"
        "class Settings:\n"
        "    heartbeat_timeout_s: float = 2.0\n"       # the config's default: found
        "    command_retries: int = field(default=3)\n"  # found through field()
        "    pose_rate_hz: float = 50.0\n"             # another value: a choice, not a copy
        "    accept_unsigned: int = 0\n"               # 0 is not False
        "def connect(url, retries=3, *, command_timeout_s=1.0, other=2.0): ...\n")
    (tmp_path / "pkg" / "sim").mkdir()
    (tmp_path / "pkg" / "sim" / "world.py").write_text("def f(command_retries=3): ...\n")
    leaves = config_leaves(default_config())
    assert defaults_declared_again(tmp_path / "pkg", leaves, ["sim/"]) == [
        "link.py:4 Settings.heartbeat_timeout_s = 2.0 (also link.heartbeat_timeout_s)",
        "link.py:5 Settings.command_retries = 3 (also link.command_retries)",
        "link.py:8 connect(command_timeout_s) = 1.0 (also link.command_timeout_s)",
    ]


# --- by use -------------------------------------------------------------------------------


def _rules(section: type) -> dict[str, Any]:
    return {f.name: f.metadata["rule"] for f in dataclasses.fields(section)}


def _candidates(value: Any, tp: Any, rule: Any) -> list[Any]:
    """Other values a setting may take, nearest first."""
    if tp is bool:
        return [not value]
    if rule.choices is not None:
        return [c for c in rule.choices if c != value]
    if tp is int:
        out = [value + 1, value - 1, rule.min, rule.max]
    elif tp is float:
        out = [value * 1.5, value * 0.5, value + 0.1, value - 0.01, rule.min, rule.max]
    elif tp == tuple[int, ...]:
        return [(*value, 1), ()]
    else:
        return []  # a free string (a path, a URL): nothing to derive from it
    return [v for v in out if v is not None and v != value
            and (rule.min is None or v >= rule.min) and (rule.max is None or v <= rule.max)]


def changed_settings(config: Config) -> Iterator[tuple[str, Config]]:
    """(section.name, a valid config with only that setting changed), for every setting that
    can take another value."""
    hints = typing.get_type_hints(Config)
    for section in dataclasses.fields(config):
        values = getattr(config, section.name)
        types = typing.get_type_hints(hints[section.name])
        for name, rule in _rules(type(values)).items():
            for candidate in _candidates(getattr(values, name), types[name], rule):
                try:
                    changed = dataclasses.replace(values, **{name: candidate})
                except config_module.ConfigError:
                    continue  # at_most / below another setting: try the next value
                yield f"{section.name}.{name}", dataclasses.replace(
                    config, **{section.name: changed})
                break


def _fields_of(obj: Any, prefix: str = "") -> Iterator[tuple[str, type, str, Any]]:
    """(path, class, field, value) of a settings object's fields, nested ones included."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        yield f"{prefix}{f.name}", type(obj), f.name, value
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from _fields_of(value, f"{prefix}{f.name}.")


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return a == b


def derivations(module: Any) -> list[Callable[[Config], Any]]:
    """The module's functions of a Config (or of its camera section) that build a settings
    object."""
    found = []
    for name, fn in sorted(vars(module).items()):
        if not inspect.isfunction(fn) or fn.__module__ != module.__name__ or name[0] == "_":
            continue
        first = next(iter(inspect.signature(fn).parameters.values()), None)
        if first is None:
            continue
        if first.annotation == "Config":
            found.append(fn)
        elif first.annotation == "CameraConfig":
            found.append(_of_camera(fn))
    return found


def _of_camera(fn: Callable[[Any], Any]) -> Callable[[Config], Any]:
    def derive(config: Config) -> Any:
        return fn(config.camera)

    derive.__name__ = fn.__name__
    return derive


def config_fed_fields_with_defaults(derive: Iterable[Callable[[Config], Any]],
                                    config: Config) -> dict[str, set[str]]:
    """Class qualname -> its fields that follow some setting yet declare a default."""
    built = []
    for fn in derive:
        base = fn(config)
        if dataclasses.is_dataclass(base):
            built.append((fn, {path: (cls, name, value)
                               for path, cls, name, value in _fields_of(base)}))
    found: dict[str, set[str]] = {}
    for _, changed in changed_settings(config):
        for fn, base in built:
            try:
                fields_now = {path: value for path, _, _, value in _fields_of(fn(changed))}
            except (ValueError, config_module.ConfigError):
                continue
            for path, (cls, name, value) in base.items():
                if _equal(fields_now.get(path), value):
                    continue
                declared = {f.name: f for f in dataclasses.fields(cls)}[name]
                if (declared.default is not dataclasses.MISSING
                        or declared.default_factory is not dataclasses.MISSING):
                    found.setdefault(f"{cls.__module__}:{cls.__qualname__}", set()).add(name)
    return found


def test_no_field_the_config_fills_has_a_default_of_its_own():
    found = config_fed_fields_with_defaults(derivations(settings_from_config), default_config())
    found = {cls: names for cls, names in found.items() if cls not in OWED}
    assert not found, "fields filled from the config that declare a default: " + "; ".join(
        f"{cls}: {', '.join(sorted(names))}" for cls, names in sorted(found.items()))


def test_the_owed_classes_still_owe():
    """An entry left in OWED after its defaults went would let the next one in unseen."""
    by_use = config_fed_fields_with_defaults(derivations(settings_from_config),
                                             default_config())
    by_name = defaults_declared_again(PACKAGE_DIR, config_leaves(default_config()), SKIPPED)
    for owed in OWED:
        assert owed in by_use or any(_owed_class(e) and owed.split(":")[1] in e
                                     for e in by_name), owed


@dataclasses.dataclass(frozen=True)
class _Drifting:
    rate_hz: float = 25.0  # a second default for link.pose_rate_hz, under another name
    retries: int = 3  # filled from link.command_retries: a default equal to the config's
    fixed_s: float = 0.5  # no setting fills it: a constant of the method, allowed


def _drifting(config: Config) -> _Drifting:
    return _Drifting(rate_hz=config.link.pose_rate_hz, retries=config.link.command_retries)


def test_a_default_under_another_name_is_found_by_use():
    found = config_fed_fields_with_defaults([_drifting], default_config())
    assert found == {f"{__name__}:_Drifting": {"rate_hz", "retries"}}


def test_every_setting_that_can_change_is_tried():
    tried = {key for key, _ in changed_settings(default_config())}
    assert {"link.pose_rate_hz", "planning.footprint", "backstop.obstacle_distance",
            "link.gcs_system_ids", "guidance.cruise_speed_m_s"} <= tried
    assert "link.url" not in tried


def test_the_derivations_are_found():
    names = {fn.__name__ for fn in derivations(settings_from_config)}
    assert {"session_settings", "planner_settings", "map_settings", "intrinsics"} <= names
