"""The ``navbench`` command line: a thin layer over the Python API.

Bad input is one line on stderr and exit code 2; nothing is half-written.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from navbench import __version__

TASKS = ("goal", "coverage", "line", "wall", "avoid", "none")  # navbench.algorithms.base.TASKS
PHYSICS = ("pymunk", "kinematic", "hybrid")  # navbench.world.sim.PHYSICS (kept here: --help imports nothing heavy)
DEFAULT_PHYSICS = "hybrid"  # navbench.sweep.config.DEFAULT_PHYSICS: `run` computes what a sweep row computes
MAX_SEED = 2**63 - 1  # navbench.episode.MAX_SEED: seeds are stored as int64


class UsageError(Exception):
    """Bad input from the command line: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _seed(text):
    """An argparse type: an integer seed in [0, 2**63 - 1] (what the tables store)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63 - 1], got {text}")
    return value


def _check_output(flag, path, suffix=None):
    """Refuse, before any work, an output file that could not be written: wrong suffix, missing or
    read-only folder, or a path that is a folder."""
    if path is None:
        return
    target = Path(path)
    folder = target.parent
    if suffix and not path.lower().endswith(suffix):
        raise UsageError(f"{flag} {path}: must be a {suffix} file")
    if not folder.is_dir():
        raise UsageError(f"{flag} {path}: folder {folder} does not exist")
    if target.is_dir():
        raise UsageError(f"{flag} {path}: is a folder, not a file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: cannot write in folder {folder}")


def _write_outputs(outputs):
    """Write every ``(path, write)`` all or nothing (:func:`navbench.fileio.atomic_write_all`): an
    error leaves nothing new behind and every earlier file at those paths as it was."""
    from navbench.fileio import atomic_write_all

    try:
        atomic_write_all(outputs)
    except OSError as exc:
        raise UsageError(f"{exc.filename}: cannot write ({exc.strerror or exc})") from None


MAP_FLAGS = {"resolution": "--resolution", "scale": "--scale", "unknown": "--unknown", "simplify": "--simplify",
             "start": "--start", "goal": "--goal"}  #: map reader options and their flags


def _world_from_args(args):
    from navbench.world import World, random_world
    from navbench.world.scenarios import scenario

    map_options = {k: getattr(args, k) for k in MAP_FLAGS if getattr(args, k, None) is not None}
    if map_options and not args.map:
        raise UsageError(f"{', '.join(MAP_FLAGS[k] for k in map_options)}: only for a map; "
                         "give the map with --map FILE")
    if args.map:
        if args.clutter is not None or args.size is not None:
            raise UsageError("--clutter/--size describe a random world; they cannot be combined with --map")
        for key in ("start", "goal"):
            if key in map_options:
                map_options[key] = tuple(map_options[key])
        return World.from_rosmap(Path(args.map), seed=args.world_seed, **map_options)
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

    _check_output("--out", args.out, ".png")
    _check_output("--export", args.export, ".geojson")
    world = _world_from_args(args)
    _write_outputs([(args.out, lambda tmp: save_world(world, tmp)),
                    (args.export, lambda tmp: world.to_geojson(tmp))])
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


def _parse_sets(pairs):
    """``key=value`` pairs, each value parsed as a YAML scalar."""
    import yaml

    params = {}
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise UsageError(f"--set {pair!r}: expected key=value")
        try:
            value = yaml.safe_load(text) if text else None
        except yaml.YAMLError:
            raise UsageError(f"--set {key}: cannot parse value {text!r}") from None
        if isinstance(value, (dict, list)) or value is None:
            raise UsageError(f"--set {key}: expected a scalar value, got {text!r}")
        params[key] = value
    return params


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_json_value(v) for v in value]
    return value


def cmd_run(args):
    import json

    from navbench.algorithms import registry
    from navbench.episode import Episode, run_episode

    cls = registry.get(args.algorithm)
    params = cls.Params.from_dict(_parse_sets(args.set), where=cls.name)
    if not (math.isfinite(args.duration) and 0 < args.duration <= 7 * 24 * 3600):
        raise UsageError(f"--duration {args.duration:g}: must be a positive number of seconds (at most a week)")
    _check_output("--trajectory", args.trajectory, ".parquet")
    _check_output("--plot", args.plot, ".png")
    _check_animate(args)
    world = _world_from_args(args)
    episode = Episode(args.algorithm, world, params=params.to_dict(), seed=args.seed,
                      duration=args.duration, task=args.task, physics=args.physics)
    recorder = _recorder(args, episode)
    result = run_episode(episode, frames=recorder)

    def trajectory(tmp):
        import pandas as pd

        pd.DataFrame(result.trajectory, columns=["t", "x", "y", "theta"]).to_parquet(tmp, index=False)

    def plot(tmp):
        from navbench.plot import save_run

        save_run(result, tmp)

    _write_outputs([(args.trajectory, trajectory), (args.plot, plot), _animation(args.animate, result, recorder)])
    metrics = {k: _json_value(v) for k, v in result.metrics.items()}
    if args.json:
        print(json.dumps(metrics))
    else:
        for key, value in metrics.items():
            print(f"{key:>16}: {value}")
    return 0


def _check_animate(args):
    """Refuse a bad ``--animate`` target or frame options before anything runs."""
    if not args.animate:
        return
    from navbench.animate import check_target

    check_target(args.animate)
    _check_output("--animate", args.animate)
    if not (math.isfinite(args.fps) and 0 < args.fps <= 60):
        raise UsageError(f"--fps {args.fps:g}: must be in (0, 60] frames per second")
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise UsageError(f"--speed {args.speed:g}: must be a positive number of simulated seconds per video second")
    if not 2 <= args.max_frames <= 10_000:
        raise UsageError(f"--max-frames {args.max_frames}: must be between 2 and 10000")


def _recorder(args, episode):
    """The frame hook of ``--animate`` (None without it)."""
    if not args.animate:
        return None
    from navbench.animate import FrameRecorder

    return FrameRecorder(episode.duration, episode.dt, fps=args.fps, speed=args.speed, max_frames=args.max_frames)


def _animation(path, result, recorder):
    """The ``(path, write)`` output of ``--animate`` ((None, None) without it) for :func:`_write_outputs`."""
    if recorder is None:
        return None, None

    def write(tmp):
        from navbench.animate import animate

        animate(result, recorder, tmp)
        print(f"animation: {len(recorder.frames)} frames at {recorder.fps:g} frames/s, "
              f"{recorder.speed:g} simulated s per video s -> {path}", file=sys.stderr)

    return path, write


def cmd_algorithms(args):
    from navbench.algorithms import available

    for name, cls in available().items():
        print(f"{name}: {cls.description} [task {cls.task}; sensors {', '.join(sorted(cls.sensors)) or 'none'}]")
        for pname, default, unit, source, doc in cls.Params.describe():
            print(f"    {pname} = {default!r} ({unit}; {source}): {doc}")
    return 0


def cmd_sweep(args):
    from navbench.sweep import run_sweep

    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other")
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise UsageError(f"--workers {args.workers}: must be between 1 and 1024")
    counts, _ = run_sweep(args.config, out=args.out, workers=args.workers, resume=args.resume,
                          overwrite=args.overwrite, quick=args.quick, force=args.force,
                          executor=args.executor, scheduler=args.scheduler, progress=not args.no_progress)
    return 1 if counts["failed"] else 0


def cmd_check(args):
    from navbench.sweep import MAX_HOURS, check

    config, runs, cost, _ = check(args.config, quick=args.quick)
    print(f"{config.source}: valid; {cost}")
    if cost.wall_seconds > MAX_HOURS * 3600:
        print(f"note: over {MAX_HOURS:g} h; `navbench sweep` will need --force")
    return 0


def cmd_report(args):
    from navbench.sweep import report

    folder = Path(args.folder)
    if not (folder / "runs.parquet").exists():
        raise UsageError(f"{folder}: no runs.parquet here (not a finished sweep folder)")
    report(folder)
    return 0


def cmd_replay(args):
    from navbench.metrics import METRICS_VERSION
    from navbench.sweep.replay import metrics_version, replay, rounding_only

    _check_output("--plot", args.plot, ".png")
    _check_animate(args)
    run, record, diffs = replay(args.folder, args.run_id)
    outputs = []
    if args.plot:
        from navbench.plot import save_trajectory

        world = run.world.build(run.world_seed)
        outputs.append((args.plot, lambda tmp: save_trajectory(world, record, tmp)))
    if args.animate:  # the run once more, watched (the hook changes nothing in it)
        from navbench.episode import run_episode
        from navbench.sweep.runner import episode_of

        episode = episode_of(run, run.world.build(run.world_seed), trajectory_hz=10.0)
        recorder = _recorder(args, episode)
        outputs.append(_animation(args.animate, run_episode(episode, frames=recorder), recorder))
    _write_outputs(outputs)
    if diffs:
        for key, (old, new) in diffs.items():
            print(f"{key}: stored {old!r}, replayed {new!r}")
        print(f"run {args.run_id}: NOT reproduced ({len(diffs)} columns differ)")
        rounding = rounding_only(diffs)
        if rounding is not None:
            print(f"every difference is in the last digits (at most {rounding:.1e} relative): floating-point "
                  "rounding, as another CPU's vector instructions give (docs/sweeps.md#reproducing-a-run)")
        version = metrics_version(args.folder)
        if version != METRICS_VERSION:
            print(f"{args.folder} was computed with metric version {version}; this navbench computes version "
                  f"{METRICS_VERSION} (see docs/metrics.md): recompute the folder to compare")
        return 1
    print(f"run {args.run_id}: reproduced exactly ({record.row['algorithm']} in {record.row['condition']})")
    return 0


def _add_world_options(parser):
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scenario", metavar="NAME", help="a named scenario (see `navbench scenarios`)")
    source.add_argument("--world", metavar="FILE.geojson", help="a world file")
    source.add_argument("--map", metavar="FILE.yaml|IMAGE", help="a ROS map_server YAML map or a PGM/PNG/BMP image")
    parser.add_argument("--world-seed", type=_seed, metavar="N",
                        help="seed of a random world (default 0); on a map, it draws start and goal")
    parser.add_argument("--clutter", type=float, metavar="F", help="obstacle fraction of a random world")
    parser.add_argument("--size", type=float, nargs=2, metavar=("W", "H"), help="inside of the room, m")
    parser.add_argument("--resolution", type=float, metavar="R", help="m per pixel of a bare map image")
    parser.add_argument("--scale", type=float, metavar="K", help="multiply a map's lengths (default 1)")
    parser.add_argument("--unknown", choices=("solid", "free"), help="a map's unknown cells (default solid)")
    parser.add_argument("--simplify", type=float, metavar="M", help="simplify a map's polygons, tolerance in m")
    parser.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "THETA"), help="start pose on a map")
    parser.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="goal on a map")


def _add_animate_options(parser):
    parser.add_argument("--animate", metavar="FILE.gif|FILE.mp4",
                        help="write an animation of the run (MP4 needs imageio-ffmpeg)")
    parser.add_argument("--fps", type=float, default=10.0, metavar="F", help="animation frames per second (10)")
    parser.add_argument("--speed", type=float, default=1.0, metavar="X",
                        help="simulated seconds per video second (1; raised to stay within --max-frames)")
    parser.add_argument("--max-frames", type=int, default=300, metavar="N", help="frame cap (300)")


def build_parser():
    parser = _Parser(prog="navbench", description="Fast, reproducible 2D e-puck navigation benchmarks.")
    parser.add_argument("--version", action="version", version=f"navbench {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    world = sub.add_parser("world", help="draw a world (random, scenario, GeoJSON or map) to a PNG")
    _add_world_options(world)
    world.add_argument("--out", required=True, metavar="FILE.png", help="picture to write")
    world.add_argument("--export", metavar="FILE.geojson", help="also save the world as GeoJSON")
    world.set_defaults(func=cmd_world)

    scen = sub.add_parser("scenarios", help="list the named scenario worlds")
    scen.set_defaults(func=cmd_scenarios)

    run = sub.add_parser("run", help="run one episode of an algorithm and print its metrics")
    run.add_argument("algorithm", help="a registered name (see `navbench algorithms`) or package.module:Class")
    _add_world_options(run)
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help="a controller parameter (repeat)")
    run.add_argument("--duration", type=float, default=600.0, metavar="S", help="simulated seconds (default 600)")
    run.add_argument("--seed", type=_seed, default=0, metavar="N", help="episode seed: noise, controller (default 0)")
    run.add_argument("--task", choices=TASKS, help="override the algorithm's default task")
    run.add_argument("--physics", choices=PHYSICS, default=DEFAULT_PHYSICS,
                     help="hybrid (default, as sweeps: pymunk where contact is possible), pymunk (rigid bodies "
                          "throughout) or kinematic (pure NumPy, for very large batches)")
    run.add_argument("--json", action="store_true", help="print one JSON object of metrics only")
    run.add_argument("--trajectory", metavar="FILE.parquet", help="write the trajectory (t, x, y, theta)")
    run.add_argument("--plot", metavar="FILE.png", help="draw the path on the world")
    _add_animate_options(run)
    run.set_defaults(func=cmd_run)

    algs = sub.add_parser("algorithms", help="list algorithms with their parameters")
    algs.set_defaults(func=cmd_algorithms)

    sweep = sub.add_parser("sweep", help="run a YAML sweep config on all cores")
    sweep.add_argument("config", help="a sweep config (YAML)")
    sweep.add_argument("--out", metavar="DIR", help="output folder (default results/<config name>/)")
    sweep.add_argument("--workers", type=int, metavar="N", help="worker processes (default: all cores)")
    mode = sweep.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="finish a sweep that stopped; reuse finished runs")
    mode.add_argument("--overwrite", action="store_true", help="delete the output folder and start again")
    sweep.add_argument("--quick", action="store_true", help="a reduced version: a few worlds and seeds, short")
    sweep.add_argument("--force", action="store_true", help="run even if estimated at over 24 hours")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--executor", default="local", metavar="NAME",
                       help="local (a process pool here, the default) or dask (an existing cluster)")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="the Dask scheduler's address")
    sweep.set_defaults(func=cmd_sweep)

    chk = sub.add_parser("check", help="validate a sweep config and estimate its cost, writing nothing")
    chk.add_argument("config", help="a sweep config (YAML)")
    chk.add_argument("--quick", action="store_true", help="check the reduced version")
    chk.set_defaults(func=cmd_check)

    rpl = sub.add_parser("replay", help="re-run one row of a sweep and check it reproduces its metrics")
    rpl.add_argument("folder", metavar="DIR")
    rpl.add_argument("run_id", metavar="RUN_ID")
    rpl.add_argument("--plot", metavar="FILE.png", help="draw the replayed path")
    _add_animate_options(rpl)
    rpl.set_defaults(func=cmd_replay)

    rep = sub.add_parser("report", help="rebuild tables and plots of a finished sweep folder")
    rep.add_argument("folder", metavar="DIR")
    rep.set_defaults(func=cmd_report)

    bench = sub.add_parser("bench", help="measure the engine's speed: whole steps, each kernel alone, a sweep")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--steps", type=int, default=300, metavar="N",
                       help="control steps per timed run of the 64-world scenarios (x5 for one world; default 300)")
    bench.add_argument("--repeats", type=int, default=3, metavar="N", help="timed repeats, median kept (default 3)")
    bench.add_argument("--sweep", default="configs/vacuum.yaml", metavar="CONFIG",
                       help="the sweep of scenario 4 (default configs/vacuum.yaml)")
    bench.add_argument("--full-sweep", action="store_true", help="run the whole sweep, not its --quick version")
    bench.add_argument("--keep", metavar="DIR", help="keep the sweeps of scenarios 4 and 7 in DIR/pymunk and "
                       "DIR/hybrid and compare their headline medians")
    bench.add_argument("--no-sweep", action="store_true", help="skip scenario 4")
    bench.add_argument("--no-backends", action="store_true", help="skip scenario 6 (pymunk vs kinematic, 1,024 worlds)")
    bench.add_argument("--no-gym", action="store_true", help="skip the gymnasium environments' timings")
    bench.add_argument("--no-controllers", action="store_true",
                       help="skip the goal controllers' 64-world steps against braitenberg_lidar's and the "
                            "new coverage controllers' against scenario 3's study mix")
    bench.add_argument("--no-maps", action="store_true", help="skip scenario 8 (the 40 m building map)")
    bench.add_argument("--estimates", nargs="*", metavar="CONFIG",
                       help="only compare `navbench check --quick`'s estimate with each config's measured --quick "
                            "sweep (default: every config in configs/)")
    bench.add_argument("--controller-costs", nargs="*", metavar="NAME",
                       help="only measure each controller's step and reset cost, the rows of navbench check's "
                            "CONTROLLER_COSTS (default: every registered controller)")
    bench.set_defaults(func=cmd_bench)
    return parser


def cmd_bench(args):
    import json

    from navbench import bench

    if args.steps < 1 or args.repeats < 1:
        raise UsageError("--steps and --repeats must be at least 1")
    if not args.no_sweep and not Path(args.sweep).is_file():
        raise UsageError(f"--sweep: no such config file {args.sweep} (run from the repository, or pass --no-sweep)")
    log = (lambda *a: None) if args.json else (lambda msg: print(msg, file=sys.stderr))
    if args.controller_costs is not None:
        costs = bench.controller_costs(args.controller_costs or None, repeats=args.repeats, log=log)
        print(json.dumps(costs, indent=1) if args.json else bench.format_costs(costs))
        return 0
    if args.estimates is not None:
        configs = args.estimates or sorted(str(p) for p in Path("configs").glob("*.yaml"))
        rows = bench.estimate_accuracy(configs, log=log)
        print(json.dumps(rows, indent=1) if args.json else bench.format_estimates(rows))
        return 0
    out = bench.run_all(steps=args.steps, repeats=args.repeats, sweep_config=args.sweep,
                        quick_sweep=not args.full_sweep, sweep=not args.no_sweep, log=log,
                        backends=not args.no_backends, gym=not args.no_gym, controllers=not args.no_controllers,
                        maps=not args.no_maps, keep=args.keep)
    print(json.dumps(out, indent=1) if args.json else bench.format_table(out))
    return 0


#: Errors that mean bad input (exit code 2), as (module, class): looked up only once raised, so
#: ``navbench --help`` imports none of the engine.
INPUT_ERRORS = (("navbench.world.geometry", "WorldError"), ("navbench.algorithms.base", "ParamError"),
                ("navbench.algorithms.registry", "UnknownAlgorithm"), ("navbench.episode", "EpisodeError"),
                ("navbench.sweep", "SweepError"), ("navbench.sweep.config", "ConfigError"),
                ("navbench.sweep.replay", "ReplayError"), ("navbench.animate", "AnimationError"))


def _is_input_error(exc):
    if isinstance(exc, UsageError):
        return True
    classes = [getattr(sys.modules[m], name, None) for m, name in INPUT_ERRORS if m in sys.modules]
    return any(isinstance(exc, cls) for cls in classes if isinstance(cls, type))


def main(argv=None):
    """Run a command; returns its exit code: 0, 1 (runs failed), 2 (bad input), 128 + N (signal N)."""
    try:
        args = build_parser().parse_args(argv)
        from navbench.perf import tune_allocator

        tune_allocator()
        code = args.func(args)
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
        return code
    except BrokenPipeError:  # the reader left (`navbench algorithms | head`): end quietly
        _silence_stdout()
        return 0
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP during a sweep (navbench.sweep.Interrupted)
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not turn this into a traceback
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"navbench: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum
    except Exception as exc:
        if not _is_input_error(exc):
            raise
        print(f"navbench: error: {exc}", file=sys.stderr)
        return 2


def _silence_stdout():
    """Point stdout at /dev/null, so that the interpreter's flush at exit meets no closed pipe."""
    try:
        fd = sys.stdout.fileno()
    except (OSError, ValueError, AttributeError):  # not a real file (a test's capture): nothing to flush
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
