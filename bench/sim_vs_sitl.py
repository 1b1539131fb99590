"""The project's simulator against ArduPilot Copter SITL on the same scripted inputs
(bench/sitl_probes.py; the figures and tolerances in bench/sitl_figures.py): position step,
position+velocity ramp, velocity braking, GUID_TIMEOUT expiry with velocity feed-forward,
LOITER braking, message rates before any request, PARAM_SET of GUID_TIMEOUT, and boot to
armable.

Run (under `nice -n 10`; one SITL at a time, about 2 minutes of it):
  .venv/bin/python bench/sim_vs_sitl.py --arducopter PATH [--defaults FILES]
      [--sim process|memory] [--record FILE] [--sitl-from FILE]
PATH defaults to $ARDUCOPTER, FILES to copter.parm of the tree the binary was built in.
SITL is started at --speedup 1 and driven over its SERIAL0 (TCP) with pymavlink; the
simulator is `avoidd sim` (GUID_TIMEOUT 0.5 on its command line as well as by the
probes' PARAM_SET) over its TCP port, or with `--sim memory` the same vehicle stepped in memory
(what tests/sim/test_sim_vs_sitl.py flies). `--record FILE` writes SITL's figures and
traces as the test's data (tests/data/sitl_responses.json); `--sitl-from FILE` takes SITL's
side from such a file instead of running it.

It prints a table (probe, figure, SITL, simulator, tolerance, match) and one JSON line last:
{"sitl": {probe: figures}, "sim": {probe: figures}, "ardupilot": version, "matches": n,
"compared": n}.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidd.mavlink.codec import mavlink  # noqa: E402, F401  (MAVLINK20 before pymavlink)
from avoidd.sim.options import SimOptions  # noqa: E402
from avoidd.sim.processes import Process  # noqa: E402
from bench.sitl import (  # noqa: E402
    _listening,
    check_arducopter,
    free_instance,
    sim_argv,
    sitl_argv,
    sitl_ports,
)
from bench.sitl_figures import TOLERANCES  # noqa: E402
from bench.sitl_probes import GCS, POLL_HZ, ProbeDriver, run_in_memory  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RUN_WITHIN_S = 300.0
HOME = SimOptions().home


def drive(url: str, timeout_s: float = RUN_WITHIN_S) -> ProbeDriver:
    """The probes over a pymavlink connection, on the wall clock."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(url, source_system=GCS[0], source_component=GCS[1])
    driver = ProbeDriver()
    start = time.monotonic()
    next_poll = 0.0
    phase = ""
    try:
        while not driver.done:
            now = time.monotonic() - start
            if now > timeout_s:
                driver.error = f"not done within {timeout_s:g} s"
                break
            msg = conn.recv_match(blocking=True, timeout=0.005)
            while msg is not None:
                driver.observe(msg, time.monotonic() - start)
                msg = conn.recv_match(blocking=False)
            now = time.monotonic() - start
            if driver.phase != phase:
                phase = driver.phase
                print(f"{now:6.1f} s  {url}: {phase}", file=sys.stderr, flush=True)
            if now >= next_poll:
                for out in driver.poll(now):
                    conn.mav.send(out)
                next_poll = max(next_poll + 1.0 / POLL_HZ, now)
    finally:
        conn.close()
    return driver


def _serve(name: str, argv: list[str], port: int, work: Path) -> Process:
    proc = Process(name, argv, cwd=work, env={"PYTHONPATH": str(ROOT), "MAVLINK20": "1"},
                   log=work / f"{name}.log")
    end = time.monotonic() + 30
    while not _listening(port):
        if time.monotonic() > end or proc.proc.poll() is not None:
            proc.stop()
            raise SystemExit(f"{name} never listened on {port}: {' | '.join(proc.lines[-5:])}")
        time.sleep(0.1)
    return proc


def run_sitl(args: argparse.Namespace) -> dict:
    work = args.out / "sitl"
    work.mkdir(parents=True, exist_ok=True)
    instance = free_instance()
    port = sitl_ports(instance)[0]
    proc = _serve("sitl", sitl_argv(args.arducopter, args.defaults, instance, HOME), port, work)
    try:
        driver = drive(f"tcp:127.0.0.1:{port}")
    finally:
        proc.stop()
    result = driver.result()
    result["sitl"] = {"speedup": 1, "model": "+",
                      "defaults": [Path(f).name for f in args.defaults.split(",")]}
    result["traces"] = {k: t.downsampled() for k, t in driver.traces.items()}
    return result


def run_sim(args: argparse.Namespace) -> dict:
    if args.sim == "memory":
        return run_in_memory().result()
    work = args.out / "sim"
    work.mkdir(parents=True, exist_ok=True)
    port = sitl_ports(free_instance())[0]
    argv = sim_argv(port, HOME)
    proc = _serve("sim", argv, port, work)
    try:
        driver = drive(f"tcp:127.0.0.1:{port}")
    finally:
        proc.stop()
    return driver.result()


def compare(sitl: dict, sim: dict) -> list[tuple[str, str, float | None, float | None, float,
                                                 bool]]:
    """(probe, figure, SITL, simulator, tolerance, match) for every toleranced figure."""
    rows = []
    for (probe, fig), tol in TOLERANCES.items():
        a = sitl.get(probe, {}).get(fig)
        b = sim.get(probe, {}).get(fig)
        ok = a is not None and b is not None and abs(a - b) <= tol + 1e-9
        ok = ok or (a is None and b is None)
        rows.append((probe, fig, a, b, tol, ok))
    return rows


def record_text(result: dict) -> str:
    """SITL's result as the tests' data file: a key a line, each probe's trace on one."""
    lines = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in result.items() if k != "traces"]
    traces = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in result["traces"].items()]
    return "{\n" + ",\n".join(lines + [' "traces": {\n' + ",\n".join(traces) + "\n }"]) + \
        "\n}\n"


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:g}"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arducopter", type=Path, default=os.environ.get("ARDUCOPTER"))
    parser.add_argument("--defaults", default=None)
    parser.add_argument("--sim", choices=("process", "memory"), default="process")
    parser.add_argument("--record", type=Path, default=None,
                        help="write SITL's figures and traces here (the tests' data)")
    parser.add_argument("--sitl-from", type=Path, default=None,
                        help="SITL's side from a recorded file instead of running SITL")
    parser.add_argument("--out", type=Path, default=Path("out/sim_vs_sitl"))
    args = parser.parse_args(argv)
    if args.sitl_from is None:
        check_arducopter(parser, args, "or set $ARDUCOPTER, or --sitl-from FILE")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.sitl_from is not None:
        sitl = json.loads(args.sitl_from.read_text())
    else:
        sitl = run_sitl(args)
        if args.record is not None:
            args.record.write_text(record_text(sitl))
    sim = run_sim(args)
    for side, res in (("sitl", sitl), ("sim", sim)):
        if res.get("error"):
            print(f"{side}: {res['error']}")
    rows = compare(sitl["figures"], sim["figures"])
    print(f"{'probe':13} {'figure':22} {'SITL':>8} {'sim':>8} {'tol':>6}  match")
    for probe, fig, a, b, tol, ok in rows:
        print(f"{probe:13} {fig:22} {_fmt(a):>8} {_fmt(b):>8} {tol:>6g}  {'yes' if ok else 'no'}")
    version = f"{sitl.get('sw_version')} ({sitl.get('git_hash')})"
    print(f"ArduPilot: {version}")
    print(json.dumps({"sitl": sitl["figures"], "sim": sim["figures"], "ardupilot": version,
                      "matches": sum(r[5] for r in rows), "compared": len(rows)}))
    return 0 if not (sitl.get("error") or sim.get("error")) else 1


if __name__ == "__main__":
    sys.exit(main())
