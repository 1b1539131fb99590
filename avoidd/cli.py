"""`avoidd` command line: run (and record) the daemon, replay or report a recording, the
simulator, the demo, or check a config file.

The drone installs avoidd without extras, so nothing here imports the simulator, open3d or
matplotlib unless the subcommand that needs them runs: `sim` and `demo` get their options
only when named on the command line (`avoidd --help` lists them without loading them).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from avoidd import __version__

# Modules an extra brings, and the extra that brings them.
EXTRA_OF_MODULE = {"open3d": "sim", "fcl": "sim", "matplotlib": "plots"}
# Subcommands whose options live in a module that needs an extra: name -> (module, help).
LAZY_COMMANDS = {
    "sim": ("avoidd.sim.cli", "run the built-in ArduPilot-like vehicle simulator"),
    "demo": ("avoidd.sim.demo", "fly a sample mission in the simulator and report it"),
}


class MissingExtra(Exception):
    """A subcommand needs a module that only one of the package's extras installs."""

    def __init__(self, command: str, err: ModuleNotFoundError) -> None:
        extra = EXTRA_OF_MODULE.get((err.name or "").split(".")[0], "sim")
        super().__init__(f"avoidd {command}: needs the '{extra}' extra ({err.name} is not "
                         f"installed): pip install 'avoidd[{extra}]'")


def extra_missing(err: ModuleNotFoundError) -> bool:
    """Whether the module that failed to import is one an extra provides (and not a bug)."""
    return (err.name or "").split(".")[0] in EXTRA_OF_MODULE


def _run(args: argparse.Namespace) -> int:
    import asyncio

    from avoidd.app import run_daemon
    from avoidd.config import ConfigError, load_config
    from avoidd.errors import ChildError, LinkError, ViewError
    from avoidd.sensing.recording import RecordingError

    duration_s = getattr(args, "duration_s", None)
    if duration_s is not None and not (duration_s > 0 and math.isfinite(duration_s)):
        print("avoidd: --duration-s must be a positive number", file=sys.stderr)
        return 2
    try:
        config = load_config(args.config)
    except ConfigError as err:
        print(f"avoidd: {err}", file=sys.stderr)
        return 2
    _setup_logging(args.log_level or config.logging.level)
    try:
        asyncio.run(run_daemon(config, args.record, duration_s, args.config))
    except ConfigError as err:  # the signing key file, read as the daemon starts
        print(f"avoidd: {err.with_source(args.config)}", file=sys.stderr)
        return 2
    except (RecordingError, LinkError, ViewError) as err:  # a link retried while it could open
        print(f"avoidd: {err}", file=sys.stderr)
        return 2
    except ChildError as err:
        print(f"avoidd: {err}", file=sys.stderr)
        return 1
    return 0


def _replay(args: argparse.Namespace) -> int:
    from avoidd.replay import main

    _setup_logging(args.log_level or "warning")
    try:
        return main(args)
    except ModuleNotFoundError as err:
        if not extra_missing(err):
            raise
        raise MissingExtra("replay --png", err) from err


def _report(args: argparse.Namespace) -> int:
    from avoidd.report.main import main

    _setup_logging(args.log_level or "warning")
    truth = None
    if args.world is not None:
        try:
            truth = _world_clearance(args)
        except ModuleNotFoundError as err:
            if not extra_missing(err):
                raise
            raise MissingExtra("report --world", err) from err
        if truth is None:
            return 2
    return main(args, truth)


def _world_clearance(args: argparse.Namespace):
    """The true world's clearance for `report --world` (the simulator's extra), or None
    with the problem said."""
    from avoidd.config import ConfigError, default_config, load_config
    from avoidd.settings_from_config import airframe_half_m
    from avoidd.sim.report_truth import true_clearance
    from avoidd.sim.world import load_world
    from avoidd.sim.world_file import WorldError

    try:
        world = load_world(args.world)
        config = default_config() if args.config is None else load_config(args.config)
    except (WorldError, ConfigError, OSError) as err:
        print(f"avoidd report: {err}", file=sys.stderr)
        return None
    half = airframe_half_m(config)
    return lambda rec: true_clearance(rec, world, half)


def _check_config(args: argparse.Namespace) -> int:
    from avoidd.check_config import check_config_main

    return check_config_main(args.file)


def _sim(args: argparse.Namespace) -> int:
    from avoidd.sim.cli import main

    _setup_logging(args.log_level or "info")
    return main(args)


def _demo(args: argparse.Namespace) -> int:
    from avoidd.sim.demo import main

    _setup_logging(args.log_level or "warning")
    return main(args)


def _command_of(argv: list[str]) -> str | None:
    """The subcommand named in argv (the first word that is not an option or its value)."""
    words = iter(argv)
    for word in words:
        if word == "--log-level":
            next(words, None)
        elif not word.startswith("-"):
            return word
    return None


def _add_lazy_arguments(parser: argparse.ArgumentParser, command: str) -> None:
    import importlib

    try:
        module = importlib.import_module(LAZY_COMMANDS[command][0])
    except ModuleNotFoundError as err:
        if not extra_missing(err):
            raise
        raise MissingExtra(command, err) from err
    module.add_arguments(parser)


def _setup_logging(level: str) -> None:
    from avoidd.log_setup import setup_logging

    setup_logging(level)


class _PrintDataDir(argparse.Action):
    def __init__(self, option_strings: list[str], dest: str, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from avoidd.resources import data_dir

        print(data_dir())
        parser.exit()


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with argv, the options of `sim`/`demo` are loaded only if argv names them
    (without argv, always: a caller that builds the parser to inspect it sees everything)."""
    levels = ("debug", "info", "warning", "error")
    parser = argparse.ArgumentParser(prog="avoidd", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"avoidd {__version__}")
    parser.add_argument("--log-level", choices=levels)
    parser.add_argument("--data-dir", action=_PrintDataDir,
                        help="print the folder of the shipped config.yaml, systemd/ unit, "
                             "worlds/ and missions/, and exit")
    # Also accepted after the subcommand; SUPPRESS keeps one given before it.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--log-level", choices=levels, default=argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=text, parents=[common])

    run = add("run", "run the avoidance daemon")
    run.add_argument("--config", default="config.yaml", help="YAML configuration file")
    run.add_argument("--record", type=Path, metavar="DIR",
                     help="record the flight into DIR, as `avoidd record` does")
    run.set_defaults(func=_run)

    record = add(
        "record", "run the daemon (it flies as usual) and record the flight: MAVLink "
        "into DIR/mavlink.tlog, depth frames into DIR/frames/")
    record.add_argument("--config", default="config.yaml", help="YAML configuration file")
    record.add_argument("--out", dest="record", type=Path, required=True, metavar="DIR",
                        help="recording folder (created; refused if it holds a recording)")
    record.add_argument("--duration-s", type=float, metavar="S",
                        help="stop after S seconds (default: at SIGINT or SIGTERM)")
    record.set_defaults(func=_run)

    replay = add("replay", "rebuild the map from a recording, as fast as the CPU allows, "
                 "and print the perception statistics")
    replay.add_argument("folder", type=Path, help="recording folder (from avoidd record)")
    replay.add_argument("--config", help="YAML configuration (default: built-in defaults); "
                        "use the one the flight was recorded with")
    replay.add_argument("--png", type=Path, metavar="OUT.png",
                        help="also draw the occupied voxels from above into OUT.png")
    replay.set_defaults(func=_replay)

    report = add("report", "write a flight report (one self-contained HTML page) from a "
                 "recording: track over the map, altitude, speed, holds, replans, clearance, "
                 "mission items, STATUSTEXTs")
    report.add_argument("folder", type=Path, help="recording folder (from avoidd record)")
    report.add_argument("--config", help="YAML configuration (default: built-in defaults); "
                        "use the one the flight was recorded with")
    report.add_argument("--out", type=Path, metavar="FILE.html",
                        help="where to write the page (default: FOLDER/report.html)")
    report.add_argument("--world", type=Path, metavar="WORLD.yaml",
                        help="the simulator's world the flight was flown in: adds the "
                        "clearance to the true world (needs the 'sim' extra)")
    report.add_argument("--background", action="store_true",
                        help="run at a lower priority (the daemon's report after landing)")
    report.set_defaults(func=_report)

    check = add("check-config", "validate a configuration file and exit")
    check.add_argument("file")
    check.set_defaults(func=_check_config)

    wanted = None if argv is None else _command_of(argv)
    for name, func in (("sim", _sim), ("demo", _demo)):
        lazy = add(name, LAZY_COMMANDS[name][1])
        if argv is None or wanted == name:
            _add_lazy_arguments(lazy, name)
        lazy.set_defaults(func=func)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser(argv).parse_args(argv)
        return args.func(args)
    except MissingExtra as err:
        print(err, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
