"""bench/scenarios.py's world list: names, generated kinds with counts, files, bad names."""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import pytest
from run_results import run_result

from avoidd.sim.confidence import lower_bound, upper_bound
from avoidd.sim.scenario import WORLDS, ScenarioError
from avoidd.sim.worldgen import KINDS, generate, write_generated

_PATH = Path(__file__).parents[2] / "bench" / "scenarios.py"
_spec = importlib.util.spec_from_file_location("bench_scenarios", _PATH)
assert _spec and _spec.loader
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _args(**kw) -> argparse.Namespace:
    base = {"worlds": None, "kinds": None, "gen_count": 2, "world": [], "mission": []}
    return argparse.Namespace(**{**base, **kw})


def test_the_default_set_is_the_shipped_five_and_every_kind() -> None:
    worlds = [w for w, _ in bench._world_list(_args())]
    assert worlds[:5] == list(WORLDS)
    assert worlds[5:] == [f"gen:{k}:{i}" for k in KINDS for i in range(2)]


def test_names_kinds_and_files(tmp_path: Path) -> None:
    world, mission = write_generated(generate("beam", 0), tmp_path)
    got = bench._world_list(_args(worlds="narrow_corridor,gen:thin:7,gen:window",
                                  kinds="dead_end", gen_count=1, world=[world],
                                  mission=[mission]))
    assert got == [("narrow_corridor", None), ("gen:thin:7", None), ("gen:window:0", None),
                   ("gen:dead_end:0", None), (str(world), str(mission))]


@pytest.mark.parametrize("kw, what", [
    ({"worlds": "moon"}, "unknown 'moon'"), ({"kinds": "windows"}, "unknown kind"),
    ({"world": [Path("/nonexistent.yaml")]}, "cannot read world file"),
    ({"mission": [Path("m.waypoints")]}, "needs a --world"),
])
def test_bad_lists_say_what_is_wrong(kw: dict, what: str) -> None:
    with pytest.raises((ValueError, ScenarioError), match=what):
        bench._world_list(_args(**kw))


def test_the_summary_gives_rates_with_their_bounds_overall_and_per_kind() -> None:
    thin = [run_result(f"gen:thin:{i}", 0, clear=0.1 * i, flown=10.0 + i) for i in range(10)]
    window = [run_result("gen:window:0", s, collided=s == 0, finished=s != 1, clear=-0.1 * s)
              for s in range(4)]
    summary = bench._summary(thin + window)
    assert summary["runs"] == 14 and "per_kind" in summary and "min_clearance_m" in summary
    assert summary["collision_rate"] == pytest.approx(1 / 14, abs=1e-6)
    assert summary["collision_rate_upper95"] == pytest.approx(upper_bound(1, 14), abs=1e-6)
    assert summary["finished_rate"] == pytest.approx(13 / 14, abs=1e-6)
    assert summary["finished_rate_lower95"] == pytest.approx(lower_bound(13, 14), abs=1e-6)
    by_kind = summary["by_kind"]
    assert set(by_kind) == {"gen:thin", "gen:window"}
    thin_figures = by_kind["gen:thin"]
    assert thin_figures["flights"] == 10 and thin_figures["collisions"] == 0
    assert thin_figures["collision_rate"] == 0.0
    assert thin_figures["collision_rate_upper95"] == pytest.approx(1 - 0.05 ** 0.1, abs=1e-6)
    assert thin_figures["min_clearance_m_p5"] == 0.0  # nearest rank: the worst of ten
    assert thin_figures["min_clearance_m_p50"] == 0.4
    assert thin_figures["path_ratio_p50"] == 1.4 and thin_figures["path_ratio_p99"] == 1.9
    assert thin_figures["time_ratio_p95"] == 1.2
    assert by_kind["gen:window"]["collisions"] == 1 and by_kind["gen:window"]["finished"] == 3
    table = bench._confidence_table(summary)
    assert "gen:thin" in table and "25.89 %" in table and table.splitlines()[-1].startswith("all")
    json.dumps(summary)  # the last line is JSON


def test_path_and_time_ratios_are_over_the_finished_flights() -> None:
    figures = bench._confidence_figures([
        run_result("gen:beam:0", 0, flown=11.0, time_ratio=1.5),
        run_result("gen:beam:1", 0, finished=False, flown=30.0, time_ratio=0.4)])
    assert figures["path_ratio_p99"] == 1.1 and figures["time_ratio_p50"] == 1.5
    assert figures["min_clearance_m_p50"] == 0.5  # clearance: every flight
