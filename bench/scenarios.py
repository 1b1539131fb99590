"""The scenario suite: the shipped worlds and generated ones with their missions, several
seeds, flown in memory with the simulated camera, perception and planning on board, in our
mode and in the thesis's stop-and-go mode on the same seeds, judged against the true world.

Run: .venv/bin/python bench/scenarios.py [--quick] [--seeds N] [--seed S] [--jobs J]
  [--ray [ADDRESS]] [--out DIR] [--worlds NAMES] [--kinds KINDS|all] [--gen-count N]
  [--gen-seeds N] [--world FILE [--mission FILE]] [--no-png] [--no-repro]
--worlds takes shipped names, gen:KIND (--gen-count worlds of that kind, gen:KIND:0 up) and
gen:KIND:SEED; --kinds adds gen:KIND for each kind named (all: every kind); --world flies a
world file with its mission (default: the .waypoints file beside it), repeatable. With none
of these it flies the shipped five and --gen-count worlds of every generated kind.
Per run it prints collision, minimum clearance of the airframe, flown path over the optimum
(a visibility graph on the true world, for the drone box's footprint, within the planner's
altitude band and under any ceiling), mission time, replans and their latency (map change
to the first setpoint of the new path), and CPU; then a summary of both modes side by side,
one row per shipped world and per generated kind, and a PNG per run in --out. Figures are
measured on this machine in one run, not asserted. The last line is one JSON object, with
figures per kind and per world under "per_kind". With their confidence, overall and under
"by_kind" (per shipped world and generated kind): `flights`, `finished`, `collisions`,
`collision_rate` and its one-sided 95 % exact upper bound `collision_rate_upper95`,
`finished_rate` and `finished_rate_lower95` (avoidd.sim.confidence), the worst clearance's
percentiles `min_clearance_m_p1/p5/p50`, and over the finished flights
`path_ratio_p50/p95/p99` and `time_ratio_p50/p95/p99` (the time from the take-off top to the
goal over the optimum flown at the cruise speed).

Every failed flight (a collision, a fly-away: further off everything planned than it can
stop in, or an unfinished mission) leaves a folder in DIR/failures/<world>_<seed>_<mode>:
the world and mission as flown, the config, flight.json (seed and verdict), the PNG, a
recording of the flight flown again (`avoidd replay DIR/recording`), and repro.sh, which
flies exactly that flight again (avoidd.sim.repro). The summary lists them worst first.
--seed S flies only seed S. --ray flies each run as a Ray task (avoidd.sim.sweep), on the
cluster at ADDRESS or a local instance, results streaming back with done / total, failures
so far and the ETA; the same seeds give the same figures as the local pool with --compute
model.

--compute wall (the default) charges each plan the wall time it took here, so latencies are
this machine's and vary with its load; --compute model prices the planner's counted work
instead (avoidd.planning.compute), and every run repeats exactly, as in the tests.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avoidd.config import load_config  # noqa: E402
from avoidd.sim.confidence import lower_bound, percentiles, rate, upper_bound  # noqa: E402
from avoidd.sim.repro import (  # noqa: E402
    FAILURES_DIR,
    describe,
    failure,
    folder_name,
    repro_script,
    worst_first,
)
from avoidd.sim.scenario import (  # noqa: E402
    WORLDS,
    RunResult,
    Scenario,
    ScenarioError,
    median,
    p95,
    scenario_source,
)
from avoidd.sim.scenario_plot import format_table  # noqa: E402
from avoidd.sim.sweep import (  # noqa: E402
    Job,
    Outcome,
    Progress,
    SweepError,
    connect_ray,
    run_local,
    run_ray,
    write_files,
)
from avoidd.sim.worldgen import KINDS, is_generated, parse_name  # noqa: E402
from bench._workers import one_process_per_core  # noqa: E402

COLUMNS = [
    ("world", "world", "s"), ("seed", "seed", "d"), ("mode", "mode", "s"),
    ("ok", "done", "s"), ("collided", "hit", "s"), ("clear", "clear m", ".2f"),
    ("ratio", "path/opt", ".3f"), ("mission", "mission s", ".1f"), ("replans", "replans", "d"),
    ("p50", "replan p50 ms", ".0f"), ("p95", "replan p95 ms", ".0f"),
    ("cpu", "cpu/sim", ".2f"), ("wall", "wall s", ".1f"),
]
CLEARANCE_PERCENTILES = (1, 5, 50)  # the worst clearances are the tail that matters
RATIO_PERCENTILES = (50, 95, 99)


def _row(r: RunResult) -> dict:
    lat = sorted(r.latencies_ms)
    return {
        "world": r.scenario.label, "seed": r.scenario.seed, "mode": r.scenario.mode,
        "ok": "yes" if r.finished else "NO", "collided": "HIT" if r.collided else "-",
        "clear": r.min_clearance_m, "ratio": r.path_ratio, "mission": r.mission_s,
        "replans": r.replans, "p50": lat[len(lat) // 2] if lat else math.nan,
        "p95": r.replan_p95_ms, "cpu": r.cpu_s / max(r.sim_s, 1e-9), "wall": r.wall_s,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one seed per world")
    parser.add_argument("--seeds", type=int, default=10, help="seeds per world (default 10)")
    parser.add_argument("--worlds", default=None,
                        help="comma-separated: shipped names, gen:KIND, gen:KIND:SEED")
    parser.add_argument("--kinds", default=None,
                        help="generated kinds to fly, comma-separated, or all "
                             f"({', '.join(KINDS)})")
    parser.add_argument("--gen-count", type=int, default=None,
                        help="worlds per generated kind named without a seed (default 10, "
                             "1 with --quick)")
    parser.add_argument("--gen-seeds", type=int, default=None,
                        help="seeds per generated world (default: --seeds)")
    parser.add_argument("--world", type=Path, action="append", default=[],
                        help="a world file to fly (repeatable)")
    parser.add_argument("--mission", type=Path, action="append", default=[],
                        help="the mission of the --world in the same place (default: the "
                             ".waypoints beside the world file)")
    parser.add_argument("--modes", default="smooth,thesis")
    parser.add_argument("--thesis-seeds", type=int, default=None,
                        help="fly thesis mode on only the first N seeds (it is slow: it hovers "
                             "while it plans); time ratios use the seeds both modes flew")
    parser.add_argument("--jobs", type=int, default=None,
                        help="runs in parallel (each in its own process); default 1, which "
                             "keeps wall-clock latencies honest, or one per core with --quick")
    parser.add_argument("--out", type=Path, default=Path("out/scenarios"))
    parser.add_argument("--no-png", action="store_true", help="no PNG per run")
    parser.add_argument("--no-repro", action="store_true",
                        help="no folder per failed flight (see above)")
    parser.add_argument("--seed", type=int, default=None,
                        help="fly only this seed (of every world named)")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="fly each run as a Ray task: on the cluster at ADDRESS (auto: "
                             "the one `ray start` runs here), or without one on a local Ray "
                             "instance of every core; needs avoidd[scale]")
    parser.add_argument("--compute", choices=("wall", "model"), default="wall",
                        help="what planning costs in simulated time (see above)")
    parser.add_argument("--timeout-s", type=float, default=240.0,
                        help="simulated seconds a mission may take before it counts as "
                             "unfinished (default 240)")
    parser.add_argument("--config", type=Path, default=None,
                        help="a config.yaml to fly instead of the shipped defaults (the "
                             "suite still sets the camera mode and guidance.mode)")
    args = parser.parse_args()
    one_process_per_core()
    seeds = 1 if args.quick else args.seeds
    if args.gen_count is None:
        args.gen_count = 1 if args.quick else 10
    modes = [m for m in args.modes.split(",") if m]
    if args.seed is not None and args.seed < 0:
        parser.error(f"--seed: must be 0 or more, not {args.seed}")
    try:
        worlds = _world_list(args)
    except (ValueError, ScenarioError) as err:
        parser.error(str(err))
    out = None if args.no_png else str(args.out)
    if out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    thesis_seeds = seeds if args.thesis_seeds is None else min(seeds, args.thesis_seeds)
    config = load_config(args.config) if args.config else None
    gen_seeds = seeds if args.gen_seeds is None else args.gen_seeds
    seed_list = range(max(seeds, gen_seeds)) if args.seed is None else [args.seed]
    scenarios = [Scenario(w, seed, mode, mission=m) for seed in seed_list for w, m in worlds
                 if args.seed is not None or seed < (gen_seeds if is_generated(w) else seeds)
                 for mode in modes
                 if mode != "thesis" or args.seed is not None or seed < thesis_seeds]
    jobs = [Job(i, s, args.compute, config, args.timeout_s, png=out is not None,
                repro=not args.no_repro) for i, s in enumerate(scenarios)]
    started = time.perf_counter()
    if args.jobs is None:
        args.jobs = (os.cpu_count() or 1) if args.quick else 1
    try:
        if args.ray is None:
            outcomes = run_local(jobs, args.jobs)
        else:
            print(connect_ray(args.ray), flush=True)
            outcomes = run_ray(jobs)
        results = _fly_all(outcomes, len(jobs), args.out, started, args.compute,
                           args.timeout_s)
    except SweepError as err:
        parser.error(str(err))
    print()
    print(format_table([_row(r) for r in results], COLUMNS))
    summary = {**_summary(results), "compute": args.compute}
    print()
    print(_side_by_side(results))
    print()
    print(_confidence_table(summary))
    failed = worst_first(results)
    if failed:
        print(f"\n{len(failed)} failed flights, worst first (each a folder with repro.sh):")
        for r in failed:
            print(f"  {r.scenario.label} seed {r.scenario.seed} {r.scenario.mode}: "
                  f"{describe(r)}"
                  + ("" if args.no_repro else
                     f"\n    bash {args.out / FAILURES_DIR / folder_name(r.scenario)}/repro.sh"))
    summary["failed"] = [{"world": r.scenario.world, "seed": r.scenario.seed,
                          "mode": r.scenario.mode, "failure": failure(r),
                          "min_clearance_m": round(r.min_clearance_m, 3)} for r in failed]
    print(f"\nsuite wall time {time.perf_counter() - started:.0f} s; PNGs in {args.out}"
          if out else "")
    print(json.dumps(summary))
    return 0


def _fly_all(outcomes: Iterator[Outcome], total: int, out_dir: Path, started: float,
             compute: str, timeout_s: float) -> list[RunResult]:
    """Every outcome as it comes: its files under `out_dir` (a failure's repro.sh written
    here, where the checkout is known), a line per run with the progress, or on a terminal
    the progress on one line of its own; the results in the suite's order."""
    progress = Progress(total)
    tty = sys.stderr.isatty()
    done: list[tuple[int, RunResult]] = []
    for o in outcomes:
        write_files(out_dir, o.files)
        r = o.result
        if failure(r) is not None and any(n.startswith(FAILURES_DIR) for n in o.files):
            folder = out_dir / FAILURES_DIR / folder_name(r.scenario)
            script = folder / "repro.sh"
            script.write_text(repro_script(r, compute, timeout_s, ROOT, sys.executable))
            script.chmod(0o755)
        done.append((o.index, r))  # not its files: a sweep's PNGs would pile up
        progress.add([r])
        row = _row(r)
        line = (f"  {row['world']:<20} seed {row['seed']:>2} {row['mode']:<6} "
                f"{'ok' if r.finished else 'UNFINISHED'} clear {r.min_clearance_m:5.2f} m "
                f"ratio {r.path_ratio:5.3f} mission {r.mission_s:5.1f} s "
                f"replans {r.replans:2d}{'  ' + r.error if r.error else ''}")
        status = progress.line(time.perf_counter() - started)
        if tty:
            sys.stderr.write("\r\x1b[K")
            print(line, flush=True)
            sys.stderr.write(status)
            sys.stderr.flush()
        else:
            print(f"{line}  {status}", flush=True)
    if tty:
        sys.stderr.write("\r\x1b[K")
    return [r for _, r in sorted(done, key=lambda d: d[0])]


def _world_list(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """(world, mission file or None) for each world to fly, as the module docstring says."""
    names = [w for w in (args.worlds or "").split(",") if w]
    if args.kinds:
        kinds = KINDS if args.kinds == "all" else [k for k in args.kinds.split(",") if k]
        names += [f"gen:{k}" for k in kinds]
    if args.worlds is None and not args.kinds and not args.world:
        names = [*WORLDS, *(f"gen:{k}" for k in KINDS)]
    out: list[tuple[str, str | None]] = []
    for name in names:
        if name in WORLDS:
            out.append((name, None))
        elif is_generated(name) and name.count(":") == 1:
            kind = name.split(":", 1)[1]
            parse_name(f"{name}:0")
            out += [(f"gen:{kind}:{i}", None) for i in range(args.gen_count)]
        elif is_generated(name):
            parse_name(name)
            out.append((name, None))
        else:
            raise ValueError(f"--worlds: unknown {name!r}; known: {', '.join(WORLDS)}, "
                             f"gen:KIND or gen:KIND:SEED (kinds: {', '.join(KINDS)})")
    if len(args.mission) > len(args.world):
        raise ValueError("--mission: each needs a --world before it")
    for i, world in enumerate(args.world):
        mission = str(args.mission[i]) if i < len(args.mission) else None
        scenario_source(Scenario(str(world), 0, mission=mission))  # fail now, in one line
        out.append((str(world), mission))
    return out


def _side_by_side(results: list[RunResult]) -> str:
    rows = []
    for group in dict.fromkeys(r.scenario.group for r in results):
        count = len({r.scenario.world for r in results if r.scenario.group == group})
        row: dict = {"world": f"{group} ({count})" if is_generated(group) else group}
        for mode in ("smooth", "thesis"):
            mine = [r for r in results if r.scenario.group == group and r.scenario.mode == mode]
            if not mine:
                continue
            row[f"{mode}_hits"] = sum(r.collided for r in mine)
            row[f"{mode}_done"] = f"{sum(r.finished for r in mine)}/{len(mine)}"
            row[f"{mode}_clear"] = min(r.min_clearance_m for r in mine)
            row[f"{mode}_time"] = median([r.mission_s for r in mine])
            row[f"{mode}_ratio"] = median([r.path_ratio for r in mine])
            row[f"{mode}_p95"] = p95([x for r in mine for x in r.latencies_ms])
        rows.append(row)
    columns = [("world", "world", "s")]
    for mode in ("smooth", "thesis"):
        columns += [(f"{mode}_done", f"{mode} done", "s"), (f"{mode}_hits", "hits", "d"),
                    (f"{mode}_clear", "min clear m", ".2f"),
                    (f"{mode}_time", "median s", ".1f"), (f"{mode}_ratio", "path/opt", ".3f"),
                    (f"{mode}_p95", "replan p95 ms", ".0f")]
    present = [c for c in columns if any(c[0] in row for row in rows)]
    for row in rows:
        for key, _, _ in present:
            row.setdefault(key, math.nan)
    return format_table(rows, present)


def _summary(results: list[RunResult]) -> dict:
    ours = [r for r in results if r.scenario.mode == "smooth"]
    thesis = {(r.scenario.world, r.scenario.seed): r for r in results
              if r.scenario.mode == "thesis"}
    latencies = sorted(x for r in ours for x in r.latencies_ms)
    brakes = [x for r in ours for x in r.brake_latencies_ms]
    ratios = [r.mission_s / thesis[(r.scenario.world, r.scenario.seed)].mission_s
              for r in ours if (r.scenario.world, r.scenario.seed) in thesis
              and r.finished and thesis[(r.scenario.world, r.scenario.seed)].finished]
    return {
        "runs": len(ours),
        "finished": sum(r.finished for r in ours),
        "collisions": sum(r.collided for r in ours),
        "min_clearance_m": round(min((r.min_clearance_m for r in ours), default=math.nan), 3),
        "replans": sum(r.replans for r in ours),
        "replan_p50_ms": round(latencies[len(latencies) // 2], 1) if latencies else None,
        "replan_p95_ms": round(p95(latencies), 1) if latencies else None,
        "brake_p95_ms": round(p95(brakes), 1) if brakes else None,
        # From a mover coming into view to the first brake or replan; one never reacted to
        # before its closest approach counts as infinite (see avoidd.sim.reaction).
        "reaction_p95_ms": _p95_or_none([x for r in ours for x in r.reactions_ms]),
        "movers_met": sum(len(r.reactions_ms) for r in ours),
        # Movers touched that the camera had in view within 2 s before, and that it had not
        # (they came from behind or beside: avoidd.sim.reaction.unseen_contacts).
        "mover_contacts_seen": sum(r.contacts_seen for r in ours),
        "mover_contacts_unseen": sum(r.contacts_unseen for r in ours),
        "path_ratio_median": round(median([r.path_ratio for r in ours]), 3),
        "mission_s_median": round(median([r.mission_s for r in ours]), 2),
        "thesis_runs": len(thesis),
        "thesis_collisions": sum(r.collided for r in thesis.values()),
        "thesis_mission_s_median": round(median([r.mission_s for r in thesis.values()]), 2),
        "time_ratio_vs_thesis_median": round(median(ratios), 3) if ratios else None,
        "cpu_per_sim_s_median": round(median([r.cpu_s / max(r.sim_s, 1e-9) for r in ours]), 3),
        "per_kind": {group: _group_figures([r for r in ours if r.scenario.group == group])
                     for group in dict.fromkeys(r.scenario.group for r in ours)},
        **_confidence_figures(ours),
        "by_kind": {group: _confidence_figures([r for r in ours if r.scenario.group == group])
                    for group in dict.fromkeys(r.scenario.group for r in ours)},
    }


def _confidence_figures(runs: list[RunResult]) -> dict:
    """Flights, finished and collisions with their rates and one-sided 95 % exact bounds
    (avoidd.sim.confidence), and the percentiles of the worst clearance and of the path and
    time over the optimum: what these flights say with confidence."""
    flights, done = len(runs), sum(r.finished for r in runs)
    hits = sum(r.collided for r in runs)
    return {
        "flights": flights, "finished": done, "collisions": hits,
        "collision_rate": _rounded(rate(hits, flights)),
        "collision_rate_upper95": _rounded(upper_bound(hits, flights)),
        "finished_rate": _rounded(rate(done, flights)),
        "finished_rate_lower95": _rounded(lower_bound(done, flights)),
        **percentiles([r.min_clearance_m for r in runs], CLEARANCE_PERCENTILES,
                      "min_clearance_m"),
        # An unfinished flight's path and time end wherever it stopped: finished ones only.
        **percentiles([r.path_ratio for r in runs if r.finished], RATIO_PERCENTILES,
                      "path_ratio"),
        **percentiles([r.time_ratio for r in runs if r.finished], RATIO_PERCENTILES,
                      "time_ratio"),
    }


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 6)


def _confidence_table(summary: dict) -> str:
    """One row per shipped world and generated kind, and one for all: the rates with their
    bounds and the percentiles, as in the JSON line's "by_kind"."""
    rows = [{"kind": kind, **figures} for kind, figures in summary["by_kind"].items()]
    rows.append({**summary, "kind": "all"})
    percent = lambda v: f"{100 * v:.2f} %"  # noqa: E731
    columns = [("kind", "kind", "s"), ("flights", "flights", "d"),
               ("finished", "done", "d"), ("collisions", "hits", "d"),
               ("collision_rate", "hit rate", percent),
               ("collision_rate_upper95", "hit <= (95 %)", percent),
               ("finished_rate", "done rate", percent),
               ("finished_rate_lower95", "done >= (95 %)", percent)]
    columns += [(f"min_clearance_m_p{q:g}", f"clear p{q:g} m", ".2f")
                for q in CLEARANCE_PERCENTILES]
    columns += [(f"{what}_ratio_p{q:g}", f"{what}/opt p{q:g}", ".2f")
                for what in ("path", "time") for q in RATIO_PERCENTILES[:2]]
    return format_table(rows, columns)


def _group_figures(runs: list[RunResult]) -> dict:
    """One shipped world's or one generated kind's figures in our mode."""
    return {
        "worlds": len({r.scenario.world for r in runs}),
        "runs": len(runs),
        "finished": sum(r.finished for r in runs),
        "collisions": sum(r.collided for r in runs),
        "min_clearance_m": round(min((r.min_clearance_m for r in runs), default=math.nan), 3),
        "path_ratio_median": round(median([r.path_ratio for r in runs]), 3),
        "no_optimum": sum(not math.isfinite(r.optimum_m) for r in runs),
        "mission_s_median": round(median([r.mission_s for r in runs]), 2),
        "replan_p95_ms": round(p95([x for r in runs for x in r.latencies_ms]), 1),
        "reaction_p95_ms": _p95_or_none([x for r in runs for x in r.reactions_ms]),
        "mover_contacts_seen": sum(r.contacts_seen for r in runs),
        "mover_contacts_unseen": sum(r.contacts_unseen for r in runs),
    }


def _p95_or_none(values: list[float]) -> float | str | None:
    """p95 in ms, "never" when it is a mover never reacted to, None without any."""
    if not values:
        return None
    value = p95(values)
    return round(value, 1) if math.isfinite(value) else "never"


if __name__ == "__main__":
    sys.exit(main())
