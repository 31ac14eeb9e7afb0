"""The ``navbench`` command line: a thin layer over the Python API.

Bad input is one line on stderr and exit code 2; nothing is half-written.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from navbench import __version__


class UsageError(Exception):
    """Bad input from the command line: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _atomic_write(path, write):
    """Call ``write(tmp_path)`` and move the result to ``path`` only if it succeeded."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise UsageError(f"{path}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=path.suffix)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write ({exc.strerror})") from None
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _world_from_args(args):
    from navbench.world import World, random_world
    from navbench.world.scenarios import scenario

    generator_given = args.world_seed is not None or args.clutter is not None or args.size is not None
    if (args.scenario or args.world) and generator_given:
        raise UsageError("--world-seed/--clutter/--size describe a random world; "
                         "they cannot be combined with --scenario or --world")
    if args.scenario:
        return scenario(args.scenario)
    if args.world:
        return World.from_geojson(Path(args.world))
    kwargs = {"seed": 0 if args.world_seed is None else args.world_seed}
    if args.clutter is not None:
        kwargs["clutter"] = args.clutter
    if args.size is not None:
        kwargs["size"] = tuple(args.size)
    return random_world(**kwargs)


def cmd_world(args):
    from navbench.plot import save_world

    if not args.out.lower().endswith(".png"):
        raise UsageError(f"--out {args.out}: the picture must be a .png file")
    world = _world_from_args(args)
    _atomic_write(args.out, lambda tmp: save_world(world, tmp))
    if args.export:
        _atomic_write(args.export, lambda tmp: world.to_geojson(tmp))
    goal = "none" if world.goal is None else f"({world.goal[0]:.3f}, {world.goal[1]:.3f})"
    print(f"{world.name} world {world.hash}: start ({world.start[0]:.3f}, {world.start[1]:.3f}, "
          f"{world.start[2]:.3f}), goal {goal} -> {args.out}")
    return 0


def cmd_scenarios(args):
    from navbench.world.scenarios import describe

    rows = describe()
    width = max(len(name) for name, _ in rows)
    for name, text in rows:
        print(f"{name:<{width}}  {text}")
    return 0


def build_parser():
    parser = _Parser(prog="navbench", description="Fast, reproducible 2D e-puck navigation benchmarks.")
    parser.add_argument("--version", action="version", version=f"navbench {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    world = sub.add_parser("world", help="draw a world (random, scenario or GeoJSON) to a PNG")
    source = world.add_mutually_exclusive_group()
    source.add_argument("--scenario", metavar="NAME", help="a named scenario (see `navbench scenarios`)")
    source.add_argument("--world", metavar="FILE.geojson", help="a world file")
    world.add_argument("--world-seed", type=int, metavar="N", help="seed of a random world (default 0)")
    world.add_argument("--clutter", type=float, metavar="F", help="obstacle fraction of a random world")
    world.add_argument("--size", type=float, nargs=2, metavar=("W", "H"), help="inside of the room, m")
    world.add_argument("--out", required=True, metavar="FILE.png", help="picture to write")
    world.add_argument("--export", metavar="FILE.geojson", help="also save the world as GeoJSON")
    world.set_defaults(func=cmd_world)

    scen = sub.add_parser("scenarios", help="list the named scenario worlds")
    scen.set_defaults(func=cmd_scenarios)
    return parser


def main(argv=None):
    from navbench.world import WorldError

    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except (UsageError, WorldError) as exc:
        print(f"navbench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("navbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
