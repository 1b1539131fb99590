"""Fly the demo mission in memory under GPS noise and wind, several seeds, and report how
closely and how fast it was flown, and what the daemon's loop costs.

Run: .venv/bin/python bench/mission_flight.py [--seeds N]
Figures are ratios and distances from one run on this machine, not timed assertions.
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from avoidd.companion import Companion
from avoidd.mission.wpl import read_wpl
from avoidd.sim.in_memory import fly_mission
from avoidd.sim.options import SimOptions

DEMO = Path(__file__).resolve().parents[1] / "missions" / "demo.waypoints"


def _timed_companion() -> list[float]:
    """Wrap Companion.poll to record the wall time of each setpoint-loop tick."""
    costs: list[float] = []
    original = Companion.poll

    def poll(self, now):
        t0 = time.perf_counter()
        due = now >= self._next_tick_s
        out = original(self, now)
        if due:
            costs.append(time.perf_counter() - t0)
        return out

    Companion.poll = poll
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    items = read_wpl(DEMO)
    costs = _timed_companion()
    rows = []
    for seed in range(args.seeds):
        options = SimOptions(ekf_ready_s=2.0, position_noise_m=0.02 * (seed % 3),
                             wind_speed_m_s=1.5 * (seed % 4), wind_from_deg=37.0 * seed,
                             gust_m_s=0.5 * (seed % 4), seed=seed)
        wall0 = time.perf_counter()
        flight = fly_mission(items, options=options)
        wall = time.perf_counter() - wall0
        s = flight.summary()
        rows.append({
            "seed": seed, "noise_m": options.position_noise_m, "wind_m_s": options.wind_speed_m_s,
            "max_miss_m": max(flight.misses()), "max_dev_m": s.max_deviation_m,
            "flight_s": s.duration_s, "sim_speedup": flight.harness.now / wall,
        })
    print(f"{'seed':>4} {'noise m':>7} {'wind m/s':>8} {'max miss m':>10} {'max dev m':>9} "
          f"{'flight s':>8} {'sim x real':>10}")
    for r in rows:
        print(f"{r['seed']:>4} {r['noise_m']:>7.2f} {r['wind_m_s']:>8.1f} {r['max_miss_m']:>10.2f} "
              f"{r['max_dev_m']:>9.2f} {r['flight_s']:>8.1f} {r['sim_speedup']:>10.1f}")
    costs_us = sorted(c * 1e6 for c in costs)
    p95 = costs_us[int(0.95 * (len(costs_us) - 1))]
    period_us = 1e6 / 20
    print(f"setpoint-loop tick: median {statistics.median(costs_us):.0f} us, p95 {p95:.0f} us "
          f"= {p95 / period_us:.4f} of the 20 Hz period")
    print(json.dumps({
        "runs": len(rows),
        "max_waypoint_miss_m": round(max(r["max_miss_m"] for r in rows), 3),
        "max_deviation_m": round(max(r["max_dev_m"] for r in rows), 3),
        "median_flight_s": round(statistics.median(r["flight_s"] for r in rows), 2),
        "tick_median_us": round(statistics.median(costs_us), 1),
        "tick_p95_us": round(p95, 1),
        "tick_p95_vs_period": round(p95 / period_us, 5),
        "sim_speedup_median": round(statistics.median(r["sim_speedup"] for r in rows), 1),
    }))


if __name__ == "__main__":
    main()
