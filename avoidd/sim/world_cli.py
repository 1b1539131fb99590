"""`avoidd sim gen-world` and `avoidd sim check-world`: make a generated world's files, and
check a world file (with its mission, whether the optimum exists) before flying it.

Each prints one line. Exit codes: 0 fine, 2 a file or argument that cannot be used (the
line names the file, its line or field, and what is wrong), 1 a valid world whose mission
has no route for the drone box.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from avoidd.config import default_config
from avoidd.mission.wpl import WplError, read_wpl
from avoidd.sim.optimum import vertical_extent
from avoidd.sim.route import mission_route
from avoidd.sim.world import World
from avoidd.sim.world_file import WorldError, WorldSpec, parse_world_file
from avoidd.sim.worldgen import (
    KINDS,
    altitude_problem,
    generate,
    spot_problem,
    write_generated,
)
from avoidd.sim.yardstick import best_route, optimum_radius_m


def add_commands(parser: argparse.ArgumentParser) -> Any:
    """Add the world subcommands; return the subparsers, for `avoidd sim camera` to join."""
    sub = parser.add_subparsers(dest="sim_command", metavar="{gen-world,check-world,camera}",
                                help="instead of running the simulator (run without one)")
    gen = sub.add_parser("gen-world", help="write a generated world and its mission")
    gen.add_argument("kind", help=f"one of {', '.join(KINDS)}")
    gen.add_argument("seed", help="a whole number >= 0")
    gen.add_argument("--out", default=".", metavar="DIR",
                     help="directory for gen_KIND_SEED.yaml and .waypoints (default .)")
    check = sub.add_parser("check-world", help="check a world file (and a mission in it)")
    check.add_argument("file", help="a world YAML file")
    check.add_argument("--mission", default=None, metavar="FILE",
                       help="a QGC WPL mission: also say whether the optimum route exists")
    return sub


def run(args: argparse.Namespace) -> int:
    if args.sim_command == "gen-world":
        return _gen_world(args)
    return _check_world(args)


def _gen_world(args: argparse.Namespace) -> int:
    if args.kind not in KINDS:
        return _fail("gen-world", f"unknown kind {args.kind!r} (kinds: {', '.join(KINDS)})")
    if not str(args.seed).isdigit():
        return _fail("gen-world", f"seed: expected a whole number >= 0, got {args.seed!r}")
    try:
        g = generate(args.kind, int(args.seed))
        world, mission = write_generated(g, args.out)
    except OSError as err:
        return _fail("gen-world", f"--out: {err}")
    print(f"{g.name}: wrote {world} and {mission}")
    return 0


def _check_world(args: argparse.Namespace) -> int:
    try:
        spec = parse_world_file(args.file)
        world = World(spec)
        misplaced = _misplaced(spec)
        if misplaced:
            raise WorldError(f"{args.file}: {misplaced}")
    except WorldError as err:
        return _fail("check-world", str(err))
    summary = _summary(Path(args.file), spec)
    if args.mission is None:
        print(summary)
        return 0
    try:
        items = read_wpl(args.mission)
    except (WplError, OSError) as err:
        return _fail("check-world", str(err).splitlines()[0])
    route = mission_route(items, spec.home)
    legs = route[1:-1] if len(route) > 2 else route
    config = default_config()
    why = (altitude_problem(legs, config) or spot_problem(spec, legs) if len(legs) > 1
           else "the mission has no waypoint to fly to")
    if why is None:
        try:
            best = best_route(world, legs, config)
        except ValueError as err:
            why = str(err)
    if why is not None:
        print(f"{summary}; mission {args.mission}: no optimum: {why}")
        return 1
    print(f"{summary}; mission {args.mission}: optimum {best.length_m:.2f} m for a "
          f"{optimum_radius_m(config):.3f} m footprint")
    return 0


def _misplaced(spec: WorldSpec) -> str | None:
    """An obstacle wholly under the floor or over the ceiling: valid YAML, but a typo."""
    for i, o in enumerate(spec.obstacles):
        top, bottom = vertical_extent(o)
        if spec.floor and top >= 0.0:
            return f"obstacles[{i}]: lies wholly under the floor (its top is {-top:g} m up)"
        if spec.ceiling_m is not None and bottom <= -spec.ceiling_m:
            return (f"obstacles[{i}]: lies wholly over the {spec.ceiling_m:g} m ceiling (its "
                    f"bottom is {-bottom:g} m up)")
    return None


def _summary(path: Path, spec: WorldSpec) -> str:
    groups = {o.group for o in spec.obstacles if o.group}
    ceiling = "no ceiling" if spec.ceiling_m is None else f"ceiling {spec.ceiling_m:g} m"
    return (f"{path}: ok: world {spec.name!r}, {len(spec.obstacles)} static obstacles "
            f"({len(groups)} rigid group{'' if len(groups) == 1 else 's'}), {len(spec.moving)} "
            f"moving, {ceiling}")


def _fail(command: str, message: str) -> int:
    print(f"avoidd sim {command}: error: {message}", file=sys.stderr)
    return 2
