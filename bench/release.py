"""The release gate: a fixed sweep of the scenario suite, judged against the bars below.

Run: .venv/bin/python bench/release.py [--ray [ADDRESS]] [--out DIR] [--dry-run]
It flies 1,001 generated worlds (143 of every kind, seed 0 each) and the shipped five on
seeds 0-9, in our mode, with planning time modelled (so the figures are the same on any
machine, locally or on Ray), then says PASS or FAIL for each bar and exits 0 only if every
bar holds. The figures are the suite's (bench/scenarios.py): its summary, its failures worst
first with a repro folder each, and its JSON line, followed by the gate's own JSON line.
--dry-run lists the sweep and the command without flying anything. On two cores the sweep
takes many hours; on a Ray cluster (`--ray ADDRESS`) it takes what its CPUs allow.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avoidd.sim.scenario import WORLDS  # noqa: E402
from avoidd.sim.worldgen import KINDS  # noqa: E402

# The sweep. Changing any of these changes what "released" means: say so in the README.
WORLDS_PER_KIND = 143  # x 7 kinds: 1,001 generated worlds
GENERATED_SEEDS = 1
SHIPPED_SEEDS = 10
TIMEOUT_S = 240.0
# The bars, on our mode's flights.
MAX_COLLISIONS = 0
MIN_FINISHED_RATE = 0.99
MAX_FLYAWAYS = 0


@dataclass(frozen=True)
class Bar:
    name: str
    value: float
    bar: str
    passed: bool


def suite_args(out: Path, ray: str | None) -> list[str]:
    """bench/scenarios.py's arguments for the release sweep."""
    args = ["--worlds", ",".join(WORLDS), "--kinds", "all",
            "--gen-count", str(WORLDS_PER_KIND), "--gen-seeds", str(GENERATED_SEEDS),
            "--seeds", str(SHIPPED_SEEDS), "--modes", "smooth", "--compute", "model",
            "--timeout-s", f"{TIMEOUT_S:g}", "--jobs", "1", "--out", str(out)]
    if ray is not None:
        args += ["--ray", *([ray] if ray else [])]
    return args


def flights() -> dict[str, int]:
    """Flights per shipped world and generated kind in the sweep."""
    per = {name: SHIPPED_SEEDS for name in WORLDS}
    per.update({f"gen:{kind}": WORLDS_PER_KIND * GENERATED_SEEDS for kind in KINDS})
    return per


def judge(summary: dict) -> list[Bar]:
    """The bars against the suite's JSON summary."""
    failed = summary.get("failed", [])
    flyaways = sum(f["failure"] == "fly-away" for f in failed)
    finished_rate = summary["finished_rate"] if summary["finished_rate"] is not None else 0.0
    return [
        Bar("collisions", summary["collisions"], f"<= {MAX_COLLISIONS}",
            summary["collisions"] <= MAX_COLLISIONS),
        Bar("finished_rate", finished_rate, f">= {MIN_FINISHED_RATE:g}",
            finished_rate >= MIN_FINISHED_RATE),
        Bar("flyaways", flyaways, f"<= {MAX_FLYAWAYS}", flyaways <= MAX_FLYAWAYS),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="fly on Ray, as bench/scenarios.py --ray")
    parser.add_argument("--out", type=Path, default=Path("out/release"))
    parser.add_argument("--dry-run", action="store_true",
                        help="list the sweep and the command; fly nothing")
    args = parser.parse_args(argv)
    command = [sys.executable, str(ROOT / "bench" / "scenarios.py"),
               *suite_args(args.out, args.ray)]
    per = flights()
    print(f"release sweep: {sum(per.values())} flights")
    for name, count in per.items():
        print(f"  {name:<18} {count:>5}")
    print(f"bars: collisions <= {MAX_COLLISIONS}, finished >= {MIN_FINISHED_RATE:.0%}, "
          f"fly-aways <= {MAX_FLYAWAYS}")
    print("command: " + " ".join(command))
    if args.dry_run:
        return 0
    lines = []
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True, cwd=ROOT) as suite:
        assert suite.stdout is not None
        for line in suite.stdout:
            print(line, end="", flush=True)
            lines.append(line)
    if suite.returncode != 0 or not lines:
        print(f"FAIL: the suite exited {suite.returncode}")
        return 2
    summary = json.loads(lines[-1])
    bars = judge(summary)
    for b in bars:
        print(f"{'PASS' if b.passed else 'FAIL'} {b.name} {b.value:g} (bar {b.bar})")
    passed = all(b.passed for b in bars)
    print(f"release gate: {'PASS' if passed else 'FAIL'} "
          f"(collision rate under {100 * summary['collision_rate_upper95']:.2f} % at 95 %)")
    print(json.dumps({"release": "pass" if passed else "fail", "flights": summary["runs"],
                      "bars": {b.name: {"value": b.value, "bar": b.bar, "passed": b.passed}
                               for b in bars}}))
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
