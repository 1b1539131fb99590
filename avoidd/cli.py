"""`avoidd` command line: run the daemon, the simulator, the demo, or check a config file."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys


def _run(args: argparse.Namespace) -> int:
    from avoidd.app import run_daemon
    from avoidd.config import ConfigError, load_config

    try:
        config = load_config(args.config)
    except ConfigError as err:
        print(f"avoidd: {err}", file=sys.stderr)
        return 2
    _setup_logging(args.log_level or config.logging.level)
    asyncio.run(run_daemon(config))
    return 0


def _check_config(args: argparse.Namespace) -> int:
    from avoidd.config import check_config_main

    return check_config_main(args.file)


def _sim(args: argparse.Namespace) -> int:
    from avoidd.sim.cli import main

    _setup_logging(args.log_level or "info")
    return main(args)


def _demo(args: argparse.Namespace) -> int:
    from avoidd.demo import main

    _setup_logging(args.log_level or "warning")
    return main(args)


def _setup_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="avoidd", description=__doc__)
    parser.add_argument("--log-level", choices=("debug", "info", "warning", "error"))
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run the avoidance daemon")
    run.add_argument("--config", default="config.yaml", help="YAML configuration file")
    run.set_defaults(func=_run)

    check = sub.add_parser("check-config", help="validate a configuration file and exit")
    check.add_argument("file")
    check.set_defaults(func=_check_config)

    from avoidd.sim.cli import add_arguments as add_sim_arguments

    sim = sub.add_parser("sim", help="run the built-in ArduPilot-like vehicle simulator")
    add_sim_arguments(sim)
    sim.set_defaults(func=_sim)

    from avoidd.demo import add_arguments as add_demo_arguments

    demo = sub.add_parser("demo", help="fly a sample mission in the simulator and report it")
    add_demo_arguments(demo)
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
