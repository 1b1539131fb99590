"""How fast it may fly: the scenario suite's shipped worlds flown at a sweep of cruise speeds,
with the camera, perception and planning on board and planning time modelled, so a run
repeats exactly (`--compute model`, as in bench/scenarios.py).

Run: .venv/bin/python bench/speed.py [--quick] [--speeds 2,3,4,5,6,8] [--seeds N]
  [--worlds NAMES] [--jobs J] [--timeout-s S] [--compute model|wall]

Per world and speed it prints the flights, finished, collisions, the closest approach of the
airframe, the median mission time, and the fastest the true vehicle went (the median over
the seeds of each flight's top ground speed): the speed the cruise setting asks for is only
a ceiling, and the speed cap from seen-free space (stop inside what the camera has seen
free) is what holds the vehicle below it where the camera has not seen far. The autopilot's
own limit (WPNAV_SPEED) is set at least the cruise speed, as an integrator flying faster sets
it. A world's safe speed is the highest cruise speed at which it, and every slower one
flown, finished every mission with no collision.

The last line is one JSON object: `max_safe_speed_m_s` (the minimum over the worlds),
`max_safe_speed_by_world`, `mission_time_ratio_by_world` (the median mission time at the safe
speed over that at 3 m/s, when 3 m/s was flown and was safe), and `rows`, one per world and
speed with its figures. `--quick` flies 2 seeds (60 flights, about 10 minutes on 2 cores);
the default is 10 seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avoidd.config import Config, default_config  # noqa: E402
from avoidd.sim.scenario import WORLDS, Scenario, median, run_scenario  # noqa: E402
from avoidd.sim.sweep import format_duration  # noqa: E402
from bench._workers import one_process_per_core  # noqa: E402

SPEEDS_M_S = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
BASELINE_M_S = 3.0  # the shipped cruise speed, which mission time ratios compare against


@dataclasses.dataclass(frozen=True)
class Flight:
    world: str
    speed_m_s: float
    seed: int
    finished: bool
    collided: bool
    min_clearance_m: float
    mission_s: float
    top_speed_m_s: float
    error: str


def config_at(speed_m_s: float, base: Config | None = None) -> Config:
    """The shipped config with the cruise speed `speed_m_s` (and the hard limit no lower)."""
    base = base or default_config()
    g = base.guidance
    return dataclasses.replace(base, guidance=dataclasses.replace(
        g, cruise_speed_m_s=speed_m_s, max_speed_m_s=max(g.max_speed_m_s, speed_m_s)))


def fly(job: tuple[str, float, int, str, float]) -> Flight:
    world, speed, seed, compute, timeout_s = job
    r = run_scenario(Scenario(world, seed), config=config_at(speed), compute=compute,
                     timeout_s=timeout_s)
    return Flight(world, speed, seed, r.finished, r.collided, r.min_clearance_m, r.mission_s,
                  r.top_speed_m_s, r.error.splitlines()[0] if r.error else "")


def rows(flights: list[Flight]) -> list[dict]:
    out = []
    for world in dict.fromkeys(f.world for f in flights):
        for speed in sorted({f.speed_m_s for f in flights if f.world == world}):
            these = [f for f in flights if f.world == world and f.speed_m_s == speed]
            done = [f for f in these if f.finished]
            out.append({
                "world": world, "speed_m_s": speed, "flights": len(these),
                "finished": len(done), "collisions": sum(f.collided for f in these),
                "min_clearance_m": round(min(f.min_clearance_m for f in these), 3),
                "mission_s_p50": round(median([f.mission_s for f in done]), 2) if done
                else None,
                "top_speed_m_s_p50": round(median([f.top_speed_m_s for f in these]), 2),
            })
    return out


def safe_speeds(table: list[dict]) -> dict[str, float | None]:
    """Per world, the highest speed that, with every slower one, was clean (None: none)."""
    out: dict[str, float | None] = {}
    for world in dict.fromkeys(r["world"] for r in table):
        best = None
        for r in sorted((r for r in table if r["world"] == world), key=lambda r: r["speed_m_s"]):
            if r["finished"] < r["flights"] or r["collisions"]:
                break
            best = r["speed_m_s"]
        out[world] = best
    return out


def time_ratios(table: list[dict], safe: dict[str, float | None]) -> dict[str, float | None]:
    """Per world, the median mission at its safe speed over that at BASELINE_M_S."""
    out: dict[str, float | None] = {}
    for world, speed in safe.items():
        at = {r["speed_m_s"]: r["mission_s_p50"] for r in table if r["world"] == world}
        base = at.get(BASELINE_M_S)
        fast = at.get(speed) if speed is not None else None
        out[world] = round(fast / base, 3) if base and fast and speed >= BASELINE_M_S \
            else None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds")
    ap.add_argument("--speeds", default=",".join(f"{s:g}" for s in SPEEDS_M_S))
    ap.add_argument("--seeds", type=int, default=None, help="seeds per world (default 10)")
    ap.add_argument("--worlds", default=",".join(WORLDS))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--compute", choices=("model", "wall"), default="model")
    args = ap.parse_args(argv)
    try:
        speeds = [float(s) for s in args.speeds.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--speeds: {args.speeds!r} is not a comma-separated list of m/s")
    if not speeds or any(not 0.5 <= s <= 20.0 for s in speeds):
        ap.error(f"--speeds: each must be 0.5..20 m/s, got {args.speeds!r}")
    worlds = [w for w in args.worlds.split(",") if w]
    unknown = [w for w in worlds if w not in WORLDS]
    if unknown:
        ap.error(f"--worlds: {', '.join(unknown)} not shipped (shipped: {', '.join(WORLDS)})")
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 10)
    if seeds < 1:
        ap.error("--seeds must be at least 1")
    one_process_per_core()
    jobs = [(w, s, seed, args.compute, args.timeout_s)
            for w in worlds for s in speeds for seed in range(seeds)]
    print(f"speed sweep: {len(worlds)} worlds x {len(speeds)} speeds x {seeds} seeds = "
          f"{len(jobs)} flights, {args.jobs} at a time", flush=True)
    started = time.perf_counter()
    flights: list[Flight] = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for f in pool.map(fly, jobs):
            flights.append(f)
            elapsed = time.perf_counter() - started
            eta = elapsed / len(flights) * (len(jobs) - len(flights))
            verdict = "ok" if f.finished and not f.collided else \
                ("COLLISION" if f.collided else "UNFINISHED")
            print(f"  {f.world:16s} {f.speed_m_s:4.1f} m/s seed {f.seed:2d} {verdict:10s} "
                  f"clear {f.min_clearance_m:5.2f} m mission {f.mission_s:5.1f} s top "
                  f"{f.top_speed_m_s:4.2f} m/s  [{len(flights)}/{len(jobs)}, ETA "
                  f"{format_duration(eta)}]", flush=True)
    table = rows(flights)
    safe = safe_speeds(table)
    print("\n| world | cruise m/s | runs | finished | collisions | min clearance | "
          "median mission | median top speed |")
    print("|---|---|---|---|---|---|---|---|")
    for r in table:
        mission = "-" if r["mission_s_p50"] is None else f"{r['mission_s_p50']:.1f} s"
        print(f"| {r['world']} | {r['speed_m_s']:g} | {r['flights']} | {r['finished']} | "
              f"{r['collisions']} | {r['min_clearance_m']:.2f} m | {mission} | "
              f"{r['top_speed_m_s_p50']:.2f} m/s |")
    known = [v for v in safe.values()]
    overall = None if not known or any(v is None for v in known) else min(known)
    print(json.dumps({
        "max_safe_speed_m_s": overall, "max_safe_speed_by_world": safe,
        "mission_time_ratio_by_world": time_ratios(table, safe),
        "seeds": seeds, "speeds_m_s": speeds, "compute": args.compute,
        "wall_s": round(time.perf_counter() - started, 1), "rows": table}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
