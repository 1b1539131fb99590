"""Every failed flight a repro: failures ranked worst first, the config written back as it
was, and one cheap forced failure (a mission given 1 s) leaving its folder, whose recording
replays and whose repro.sh flies the same flight again."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from run_results import run_result

from avoidd.config import default_config, load_config
from avoidd.replay import replay_recording
from avoidd.sim.repro import (
    COLLISION,
    FLYAWAY,
    UNFINISHED,
    config_yaml,
    failure,
    suite_argv,
    worst_first,
)
from avoidd.sim.scenario import Scenario
from avoidd.sim.sweep import (
    Job,
    Progress,
    SweepError,
    connect_ray,
    fly,
    format_duration,
    write_files,
)

ROOT = Path(__file__).resolve().parents[2]


def test_failures_are_named_and_listed_worst_first() -> None:
    ok = run_result("gen:thin:1", 0)
    unfinished = run_result("gen:window:2", 0, finished=False, clear=0.4)
    late = run_result("gen:window:3", 0, finished=False, clear=0.1)
    grazed = run_result("gen:thin:4", 0, collided=True, clear=-0.02)
    deep = run_result("gen:thin:5", 1, collided=True, clear=-0.3, finished=False)
    away = run_result("gen:beam:6", 0, deviation=14.0, corridor=9.0)
    assert [failure(r) for r in (ok, unfinished, deep, away)] == \
        [None, UNFINISHED, COLLISION, FLYAWAY]
    assert worst_first([ok, unfinished, late, grazed, away, deep]) == \
        [deep, grazed, away, late, unfinished]


def test_the_config_is_written_back_as_it_was(tmp_path: Path) -> None:
    base = default_config()
    config = dataclasses.replace(
        base, guidance=dataclasses.replace(base.guidance, cruise_speed_m_s=2.5),
        link=dataclasses.replace(base.link, gcs_system_ids=(255, 7)))
    (tmp_path / "config.yaml").write_text(config_yaml(config))
    assert load_config(tmp_path / "config.yaml") == config


def test_the_command_names_the_world_the_seed_and_how_it_was_flown(tmp_path: Path) -> None:
    argv = suite_argv(Scenario("gen:thin:11", 3, "smooth"), "model", 120.0, "c.yaml")
    assert argv[:4] == ["--worlds", "gen:thin:11", "--seed", "3"]
    assert argv[argv.index("--timeout-s") + 1] == "120"
    assert argv[-2:] == ["--config", "c.yaml"]
    world = tmp_path / "mine.yaml"
    argv = suite_argv(Scenario(str(world), 0, mission=str(tmp_path / "m.waypoints")),
                      "wall", 240.0, None)
    assert argv[:4] == ["--world", str(world), "--mission", str(tmp_path / "m.waypoints")]


def test_progress_counts_failures_and_estimates_the_rest() -> None:
    progress = Progress(10)
    assert progress.line(0.0) == "[0/10 done, 0 failed, ETA ?]"
    progress.add([run_result("a", 0), run_result("a", 1, collided=True)])
    assert progress.line(60.0) == "[2/10 done, 1 failed, ETA 4 min]"
    assert format_duration(42.4) == "42 s" and format_duration(7325) == "2 h 02 min"


def test_a_failed_flight_leaves_a_folder_that_flies_it_again(tmp_path: Path) -> None:
    job = Job(0, Scenario("single_obstacle", 0), compute="model", timeout_s=1.0, png=False)
    outcome = fly(job)
    assert failure(outcome.result) == UNFINISHED
    write_files(tmp_path, outcome.files)
    folder = tmp_path / "failures" / "single_obstacle_0_smooth"
    names = {p.name for p in folder.iterdir()}
    assert {"world.yaml", "mission.waypoints", "config.yaml", "flight.json", "flight.png",
            "recording"} <= names
    record = json.loads((folder / "flight.json").read_text())
    assert record["failure"] == UNFINISHED and record["seed"] == 0
    assert record["recorded_flight_same"] is True  # --compute model: the same flight again
    replayed = replay_recording(folder / "recording", default_config())
    assert replayed.frames > 0 and replayed.messages > 0

    # The suite's own run of the same flight writes repro.sh; it must fly it the same.
    out = tmp_path / "suite"
    argv = [sys.executable, str(ROOT / "bench" / "scenarios.py"),
            *suite_argv(job.scenario, "model", 1.0, None), "--no-png", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    first = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=ROOT,
                           timeout=240)
    assert first.returncode == 0, first.stderr
    assert "1 failed flights, worst first" in first.stdout
    script = out / "failures" / "single_obstacle_0_smooth" / "repro.sh"
    again = subprocess.run(["bash", str(script), str(ROOT), sys.executable],
                           capture_output=True, text=True, env=env, timeout=240)
    assert again.returncode == 0, again.stderr
    summary, repeated = (json.loads(p.stdout.splitlines()[-1]) for p in (first, again))
    for key in ("runs", "finished", "min_clearance_m", "mission_s_median", "replans"):
        assert repeated[key] == summary[key], key
    assert repeated["failed"] == summary["failed"] != []


@pytest.mark.parametrize("argv, what", [
    (["--seed", "-1"], "--seed: must be 0 or more"),
])
def test_bad_options_say_what_is_wrong(argv: list[str], what: str) -> None:
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "scenarios.py"),
                          "--worlds", "single_obstacle", *argv], capture_output=True,
                         text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert run.returncode == 2 and what in run.stderr


def test_without_ray_the_sweep_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(SweepError, match=r"pip install 'avoidd\[scale\]'"):
        connect_ray()
