"""bench/release.py: the fixed sweep it asks the suite for, and its bars (nothing flown)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import pytest

from avoidd.sim.worldgen import KINDS, is_generated

BENCH = Path(__file__).parents[2] / "bench"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


release, scenarios = _load("release"), _load("scenarios")


def _suite_namespace(args: list[str]) -> argparse.Namespace:
    values = dict(zip(args[::2], args[1::2]))
    return argparse.Namespace(worlds=values["--worlds"], kinds=values["--kinds"],
                              gen_count=int(values["--gen-count"]), world=[], mission=[])


def test_the_sweep_is_a_thousand_generated_worlds_of_every_kind_and_the_shipped_five(
        capsys: pytest.CaptureFixture[str]) -> None:
    args = release.suite_args(Path("out"), None)
    worlds = [w for w, _ in scenarios._world_list(_suite_namespace(args))]
    generated = [w for w in worlds if is_generated(w)]
    assert len(generated) >= 1000 and len(set(generated)) == len(generated)
    assert {w.split(":")[1] for w in generated} == set(KINDS)
    assert len(worlds) - len(generated) == 5
    assert args[args.index("--compute") + 1] == "model"
    assert release.main(["--dry-run"]) == 0
    said = capsys.readouterr().out
    total = len(generated) * release.GENERATED_SEEDS + 5 * release.SHIPPED_SEEDS
    assert f"release sweep: {total} flights" in said and "bench/scenarios.py --worlds" in said
    assert release.suite_args(Path("o"), "auto")[-2:] == ["--ray", "auto"]
    assert release.suite_args(Path("o"), "")[-1] == "--ray"


def test_the_bars() -> None:
    clean = {"collisions": 0, "finished_rate": 0.995, "failed": [
        {"failure": "unfinished"}]}
    assert all(b.passed for b in release.judge(clean))
    hit = {**clean, "collisions": 1, "failed": [{"failure": "collision"}]}
    assert [b.name for b in release.judge(hit) if not b.passed] == ["collisions"]
    short = {**clean, "finished_rate": 0.98}
    assert [b.name for b in release.judge(short) if not b.passed] == ["finished_rate"]
    away = {**clean, "failed": [{"failure": "fly-away"}]}
    assert [b.name for b in release.judge(away) if not b.passed] == ["flyaways"]
