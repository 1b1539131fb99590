"""Every failed flight a repro: what a collision, a fly-away or an unfinished mission leaves
behind, so it can be looked at and flown again exactly.

A failure's folder holds the world and mission as flown (the seed's variation, as world and
.waypoints files), the config, `flight.json` (the scenario, its seed and the verdict), the
run's PNG, a recording of the flight (`avoidd replay recording` rebuilds its map), and
`repro.sh`, one command that flies exactly that flight again with the suite. The contents
are built here as bytes, so a flight on another machine (a Ray task) hands them back to the
suite, which alone writes --out.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
import tempfile
from pathlib import Path

import yaml

from avoidd.config import Config, default_config
from avoidd.mission.wpl import format_wpl
from avoidd.sensing.recording import Recorder, RecordingError
from avoidd.sim.scenario import (
    WORLDS,
    RunResult,
    Scenario,
    load_scenario,
    run_scenario,
    scenario_config,
)
from avoidd.sim.world_write import write_world
from avoidd.sim.worldgen import file_stem, is_generated

COLLISION, FLYAWAY, UNFINISHED = "collision", "fly-away", "unfinished"
_RANK = {COLLISION: 0, FLYAWAY: 1, UNFINISHED: 2}  # worst first
FAILURES_DIR = "failures"
_TEXTS_KEPT = 30  # the daemon's last STATUSTEXTs in flight.json
# A recording's frames are about 2 MB a simulated second; past this many MB of them (two
# minutes or so) the rest of a long failure is kept as MAVLink only.
RECORDING_FRAMES_MB = 256


def failure(result: RunResult) -> str | None:
    """What went wrong in `result`, the worst of it, or None for a good flight."""
    if result.collided:
        return COLLISION
    if result.flyaway:
        return FLYAWAY
    return None if result.finished else UNFINISHED


def worst_first(results: list[RunResult]) -> list[RunResult]:
    """The failed flights, collisions first (deepest first), then fly-aways (furthest
    first), then unfinished missions (closest approach first)."""
    failed = [r for r in results if failure(r) is not None]

    def key(r: RunResult) -> tuple[int, float]:
        kind = failure(r)
        assert kind is not None
        worse = -r.max_deviation_m if kind == FLYAWAY else r.min_clearance_m
        return _RANK[kind], worse if math.isfinite(worse) else math.inf

    return sorted(failed, key=key)


def folder_name(scenario: Scenario) -> str:
    """The failure's folder under --out/failures: `<world>_<seed>_<mode>`."""
    return f"{file_stem(scenario.label)}_{scenario.seed}_{scenario.mode}"


def config_yaml(config: Config) -> str:
    """`config` as a config.yaml that `load_config` reads back to the same Config."""
    sections = {f.name: _plain(dataclasses.asdict(getattr(config, f.name)))
                for f in dataclasses.fields(config)}
    return yaml.safe_dump(sections, sort_keys=False)


def _plain(value: object) -> object:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def suite_argv(scenario: Scenario, compute: str, timeout_s: float,
               config_file: str | None) -> list[str]:
    """The suite's arguments that fly `scenario` alone, as it was flown. A world file is
    named by its path as given; the seed's variation is drawn again from the seed."""
    where = ["--worlds", scenario.world] if scenario.world in WORLDS or \
        is_generated(scenario.world) else ["--world", str(Path(scenario.world).resolve())]
    if scenario.mission and "--world" in where:
        where += ["--mission", str(Path(scenario.mission).resolve())]
    argv = [*where, "--seed", str(scenario.seed), "--modes", scenario.mode,
            "--compute", compute, "--timeout-s", f"{timeout_s:g}", "--jobs", "1"]
    return argv + (["--config", config_file] if config_file else [])


def repro_script(result: RunResult, compute: str, timeout_s: float, repo: Path,
                 python: str) -> str:
    """repro.sh: flies the flight again from the checkout `repo` (or the one given as its
    first argument), its figures and PNG into `again/` beside the script."""
    s = result.scenario
    argv = suite_argv(s, compute, timeout_s, None)
    command = " ".join(shlex.quote(a) for a in argv) + ' --config "$here/config.yaml"'
    exact = "exactly" if compute == "model" else "again (--compute wall: as this machine allows)"
    return "\n".join([
        "#!/usr/bin/env bash",
        f"# {s.label} seed {s.seed} ({s.mode}): {describe(result)}",
        f"# Flies this flight {exact}: bash repro.sh [CHECKOUT] [PYTHON]",
        "set -euo pipefail",
        'here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"',
        f'cd "${{1:-{repo}}}"',
        f'exec "${{2:-{python}}}" bench/scenarios.py {command} --out "$here/again"',
        "",
    ])


def describe(result: RunResult) -> str:
    """One line: the failure and its figures."""
    kind = failure(result) or "ok"
    figures = f"min clearance {result.min_clearance_m:.2f} m"
    if kind == FLYAWAY:
        figures = (f"{result.max_deviation_m:.1f} m off every planned path (stops in "
                   f"{result.corridor_m:.1f} m); " + figures)
    if result.error:
        figures += f"; {result.error.splitlines()[0][:160]}"
    return f"{kind}, {figures}"


def flight_json(result: RunResult, compute: str, timeout_s: float,
                reflown: RunResult | None, frames_cut_s: float | None = None,
                not_recorded: str = "") -> str:
    s = result.scenario
    record = {
        "world": s.world, "seed": s.seed, "mode": s.mode, "mission": s.mission,
        "compute": compute, "timeout_s": timeout_s, "failure": failure(result),
        "collided": result.collided, "finished": result.finished,
        "min_clearance_m": _finite(result.min_clearance_m),
        "max_deviation_m": _finite(result.max_deviation_m),
        "corridor_m": _finite(result.corridor_m), "mission_s": _finite(result.mission_s),
        "path_ratio": _finite(result.path_ratio), "replans": result.replans,
        "error": result.error, "texts": result.texts[-_TEXTS_KEPT:],
        "recording": "recording" if reflown is not None else (not_recorded or None),
        # The recorded flight is a second one: with --compute model it is the same flight.
        "recorded_flight_same": None if reflown is None else _same(result, reflown),
        "recording_frames_cut_at_s": frames_cut_s,
    }
    return json.dumps(record, indent=1) + "\n"


def _same(a: RunResult, b: RunResult) -> bool:
    return (a.collided, a.finished, a.min_clearance_m, a.mission_s, a.replans) == \
        (b.collided, b.finished, b.min_clearance_m, b.mission_s, b.replans)


def _finite(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def repro_files(result: RunResult, *, compute: str, timeout_s: float,
                config: Config | None, png: bytes | None,
                record: bool = True) -> dict[str, bytes]:
    """The failure folder's files (relative names) but repro.sh, which the suite writes
    where it knows the checkout. With `record`, the flight is flown again with a recorder
    on, into `recording/`."""
    s = result.scenario
    base = config or default_config()
    flown_config = scenario_config(s.mode, base)
    world, items = load_scenario(s, flown_config)
    files: dict[str, bytes] = {
        "config.yaml": config_yaml(base).encode(),
        "mission.waypoints": format_wpl(items).encode(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        write_world(Path(tmp) / "world.yaml", world.spec,
                    f"{s.label} seed {s.seed}: the world as flown (the seed's variation)")
        files["world.yaml"] = (Path(tmp) / "world.yaml").read_bytes()
        reflown, cut_s, why = None, None, ""
        if record:
            folder = Path(tmp) / "recording"
            try:
                with Recorder(folder, own_component_id=flown_config.link.component_id,
                              max_frame_bytes=RECORDING_FRAMES_MB << 20) as rec:
                    reflown = run_scenario(s, config=config, compute=compute,
                                           timeout_s=timeout_s, recorder=rec)
                cut_s = rec.frames_cut_s
            except (RecordingError, OSError) as err:  # the folder, without a recording
                reflown, why = None, f"not recorded: {err}"
            if reflown is not None:
                for path in sorted(folder.rglob("*")):
                    if path.is_file():
                        files[str(Path("recording") / path.relative_to(folder))] = \
                            path.read_bytes()
    if png is not None:
        files["flight.png"] = png
    files["flight.json"] = flight_json(result, compute, timeout_s, reflown, cut_s,
                                       why).encode()
    return files
