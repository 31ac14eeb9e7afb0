"""Sweeps: a YAML config expanded into runs, executed on all cores, stored so nothing is lost.

``run_sweep(config_path, ...)`` is what ``navbench sweep`` does; ``check`` is
``navbench check``. The config schema and the outputs are in docs/sweeps.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import platform
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from navbench.world.epuck import CONTROL_STEP
from navbench.world.kinematic import default_substeps
from navbench.sweep.config import ConfigError, SuiteConfig, SweepConfig, expand, load_config
from navbench.sweep.grid_sweep import GridConfig
from navbench.sweep.errors import SweepError
from navbench.sweep.folder import claim
from navbench.episode import run_bytes
from navbench.metrics.coverage import COVERAGE_TASKS
from navbench.sweep.executors import EXECUTORS, ExecutorError, default_workers, make_batches
from navbench.sweep.runner import run_batch
from navbench.fileio import atomic_write
from navbench.sweep.storage import RunStore, mask_unmeasured, read_series, write_tables

#: What each controller costs a sweep's batch in CPU time, as `navbench bench --controller-costs` measures it
#: (hybrid physics, 32 ms step, random 5 m rooms at clutter 0.1; see :func:`navbench.bench.controller_costs`):
#: name -> (one_s, lone_s, per_robot_s, reset_s): s per control step of a one-robot batch (engine, the
#: controller's sensors, coverage grid, metrics, the controller); the line through 4 and 32 robots, its
#: intercept lone_s and what each robot adds, per_robot_s (a batch of one costs far less than lone_s); and s
#: of its reset per distinct world (a planner's plan, cached by world in a worker). Measured on 2026-12-18
#: 10:34-10:36 UTC on the 2-core development machine (AMD EPYC, the host since 2026-12-18; about 2.4x less CPU
#: time per sweep than the Xeon @ 2.00GHz of the earlier rows), quiet (load 0.5-0.8: nothing else running), in
#: CPU time, on main at 20e8936. The one-, 4- and 32-robot steps come from 4.8 s runs, so single rows are noisy
#: (snake_lanes' per-robot term came out 5e-7 s); the sums over a sweep are what the estimate uses:
#: `navbench check configs/vacuum.yaml` says 12 min for the 13.1 min measured on this host.
CONTROLLER_COSTS = {
    "alg1": (0.000703, 0.000926, 1.72e-05, 8e-05),
    "alg2": (0.0007, 0.00092, 1.83e-05, 5.38e-05),
    "bcd": (0.000332, 0.000474, 1.45e-05, 1),
    "boustrophedon_online": (0.000394, 0.000593, 8.92e-06, 3.63e-05),
    "braitenberg_ir": (0.000245, 0.000455, 8.78e-06, 7.39e-06),
    "braitenberg_lidar": (0.000299, 0.00049, 3.46e-05, 5.81e-05),
    "bug0": (0.000524, 0.000825, 1.18e-05, 3.69e-05),
    "bug1": (0.000647, 0.000934, 1.55e-05, 5.25e-05),
    "bug2": (0.00072, 0.000924, 1.34e-05, 5.46e-05),
    "constant": (0.0001, 0.000209, 8.83e-06, 3.81e-06),
    "dist_bug": (0.000763, 0.000928, 4.44e-05, 0.000109),
    "dwa": (0.000477, 0.000588, 0.000145, 6.24e-05),
    "line_modular": (0.000419, 0.000573, 1.35e-05, 2.53e-05),
    "line_simple": (0.00015, 0.00025, 5.23e-06, 4.87e-06),
    "planner": (0.000554, 0.000657, 7.43e-05, 0.109),
    "potential_field": (0.000407, 0.000522, 5.86e-05, 8.95e-05),
    "random": (0.000243, 0.000508, 1.63e-05, 2.05e-05),
    "roomba": (0.000346, 0.000637, 4.42e-06, 2.48e-05),
    "snake": (0.000244, 0.000434, 1.24e-05, 1.04e-05),
    "snake_lanes": (0.000865, 0.00107, 5.35e-07, 4.78e-05),
    "spiral": (0.000215, 0.00046, 1.02e-05, 1.04e-05),
    "spiral_rect": (0.000554, 0.000724, 1.92e-05, 0.00012),
    "spiral_stc": (0.000326, 0.000661, 9.49e-06, 0.000261),
    "tangent_bug": (0.00193, 0.00162, 7.43e-05, 0.000148),
    "vfh": (0.000472, 0.000781, 7.5e-05, 5.23e-05),
    "wall_follow": (0.000219, 0.000441, 9.1e-06, 9.27e-06),
    "zigzag": (0.000189, 0.000409, 7.7e-06, 1.3e-05),
}
#: the row of a controller missing from :data:`CONTROLLER_COSTS` (a plugin): Braitenberg's of its sensors
FALLBACK_COSTS = {"lidar": "braitenberg_lidar", "ir": "braitenberg_ir"}
#: the row whose lone step a batch pays once whatever its controllers (no sensors, no controller work): each
#: further controller group in a batch adds its own lone step less this one
SHARED_LONE = "constant"
#: the share of a 32 ms step's cost that its physics sub-steps take, by backend (`navbench bench`: about
#: a third on pymunk, and the kinematic backend's whole step is about 0.8x pymunk's at 64 worlds; the
#: hybrid backend's 64-world vacuum step cost 0.72x and 0.75x pymunk's in CPU time in two loaded runs of
#: 2026-12-17, 0.72 - 0.65 and 0.75 - 0.65, with 1.6 % of its robot-steps in a pymunk Space: see
#: docs/speed.md); the rest (sensors, controllers, coverage) is paid once per control step
PHYSICS_SHARE = {"pymunk": 0.35, "kinematic": 0.14, "hybrid": 0.10}
BYTES_PER_RUN_SECOND = 40.0  #: trajectory at 1 Hz plus coverage rows, compressed
MAX_HOURS = 24.0
#: CPU seconds (user time, 2-core development machine, navbench check's set-up estimate) of a worker's start
#: (importing the engine: 2.3 s measured) and of the report's plots per world condition (10.7 s for three)
WORKER_START_S = 2.3
PLOTS_S_PER_CONDITION = 3.5


@dataclass
class Estimate:
    runs: int
    robot_seconds: float
    wall_seconds: float  #: s, set-up included
    output_bytes: float
    setup_seconds: float = 0.0  #: s of the wall time that set-up takes (worlds, coverage masks, shortest paths)

    def __str__(self):
        return (f"{self.runs} runs, {self.robot_seconds:,.0f} simulated robot-seconds, "
                f"about {_duration(self.wall_seconds)} on {default_workers()} cores "
                f"({_duration(self.setup_seconds)} of set-up), about {self.output_bytes / 1e6:.1f} MB of output")


def _duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def estimate(config, runs, workers=None, worlds=None):
    """Cost of a run list: simulated robot-seconds, wall time, output size.

    Runs are packed as the sweep packs them (:func:`make_batches`, by memory too if their ``worlds``
    are given: see :func:`run_sizes`); a batch costs, per control step, a lone step plus what each
    robot adds, by controller (:func:`step_seconds`), so a sweep of small batches (a ``--quick`` one) is
    not estimated at the per-robot rate of full ones, and each planner's reset per distinct world.
    """
    robot_seconds = sum(r.duration for r in runs)
    n_workers = max(1, workers or default_workers())
    sizes = run_sizes(runs, worlds, config.trajectory_hz) if worlds else None
    packed = make_batches(runs, workers=n_workers, run_bytes=sizes)
    batches = [_batch_seconds(batch) + reset for batch, reset in zip(packed, _reset_seconds(packed, n_workers))]
    wall = max(sum(batches) / n_workers, max(batches, default=0.0))
    return Estimate(len(runs), robot_seconds, wall, robot_seconds * BYTES_PER_RUN_SECOND * config.trajectory_hz)


def run_sizes(runs, worlds, trajectory_hz):
    """{run_id: bytes} of each run's memory (:func:`navbench.episode.run_bytes`: coverage tiles only for
    the tasks that measure coverage); ``worlds``: the worlds by (condition label, world name, world
    seed), as :func:`check` builds them."""
    return {r.run_id: run_bytes(worlds[(r.world.label, r.world.name, r.world_seed)], r.duration, trajectory_hz,
                                _task(r) in COVERAGE_TASKS)
            for r in runs}


def _task(run):
    """The task a run spec runs: the config's, else its algorithm's default."""
    from navbench.algorithms import registry

    return run.task or registry.get(run.algorithm.name).task


def _batch_seconds(batch):
    """Wall seconds of one engine batch's steps on one core, at the cost of a step of its controllers
    (:func:`step_seconds`), until its longest run ends (a run that ends early, at its goal or done, is
    charged its whole duration: an upper bound)."""
    groups = {}  # the episode loop's controller groups: {(algorithm, params): robots}
    for r in batch:
        key = (r.algorithm.name, repr(r.algorithm.params))
        groups[key] = groups.get(key, 0) + 1
    sizes = [(name, n) for (name, _), n in groups.items()]
    steps = max(r.duration for r in batch) / CONTROL_STEP  # 32 ms steps; _relative_cost scales them to dt
    relative = _relative_cost(batch[0].dt, batch[0].physics) / _relative_cost(CONTROL_STEP, "hybrid")
    return steps * step_seconds(sizes) * relative


def _reset_seconds(batches, workers):
    """Seconds of each batch's controller resets (a planner's plan, cached by world in a worker): each
    (controller, world) is charged in the first batches it appears in, at most once per worker."""
    charged, out = {}, []
    for batch in batches:
        seconds = 0.0
        for key in dict.fromkeys((r.algorithm.name, r.world.label, r.world.name, r.world_seed) for r in batch):
            if charged.get(key, 0) < workers:
                charged[key] = charged.get(key, 0) + 1
                seconds += costs_of(key[0])[3]
        out.append(seconds)
    return out


def step_seconds(sizes):
    """s of one 32 ms control step on hybrid physics of a batch of controller groups ``sizes``, a list of
    (algorithm name, robots) (:data:`CONTROLLER_COSTS`): a lone robot's one-robot step; else the dearest
    group's lone step, each other group's lone step beyond what every batch pays once (:data:`SHARED_LONE`),
    and every robot's own cost."""
    if sum(n for _, n in sizes) == 1:
        return costs_of(sizes[0][0])[0]
    lones = sorted((costs_of(name)[1] for name, _ in sizes), reverse=True)
    shared = CONTROLLER_COSTS[SHARED_LONE][1]
    return lones[0] + sum(max(0.0, lone - shared) for lone in lones[1:]) + sum(
        n * costs_of(name)[2] for name, n in sizes)


def costs_of(name):
    """(one_s, lone_s, per_robot_s, reset_s) of controller ``name``: its row of :data:`CONTROLLER_COSTS`, or for a
    controller not measured, Braitenberg's of its sensors (:data:`FALLBACK_COSTS`)."""
    from navbench.algorithms import registry

    if name in CONTROLLER_COSTS:
        return CONTROLLER_COSTS[name]
    kind = "lidar" if "lidar" in registry.get(name).sensors else "ir"
    return CONTROLLER_COSTS[FALLBACK_COSTS[kind]]


def _relative_cost(dt, physics):
    """Cost of a simulated second at control step ``dt`` (s) on ``physics``, relative to 32 ms on pymunk:
    the physics share scales with the sub-steps per simulated second, the rest with the control steps."""
    steps = CONTROL_STEP / dt  # control steps per simulated second, relative to 32 ms
    substeps = steps * default_substeps(dt) / default_substeps(CONTROL_STEP)
    return PHYSICS_SHARE[physics] * substeps + (1.0 - PHYSICS_SHARE["pymunk"]) * steps


def check(config_path, quick=False, workers=None):
    """Validate a config and every world of its expansion: (config, runs, estimate, worlds)."""
    config = load_config(config_path) if not isinstance(config_path, (GridConfig, SweepConfig)) else config_path
    if isinstance(config, SuiteConfig):
        checked = [check(part, quick=quick, workers=workers) for part in config.parts]
        total = Estimate(sum(c[2].runs for c in checked), sum(c[2].robot_seconds for c in checked),
                         sum(c[2].wall_seconds for c in checked), sum(c[2].output_bytes for c in checked),
                         sum(c[2].setup_seconds for c in checked))
        return config, [], total, {}
    if is_grid(config):
        seeds = config.seeds[:1] if quick else config.seeds
        n = len(seeds) * len(config.algorithms)
        return config, [], Estimate(n, 0.0, 0.001 * n, 200.0 * n), {}
    runs = expand(config, quick=quick)
    started = time.perf_counter()
    worlds = _build_worlds(runs)
    generation = time.perf_counter() - started
    cost = estimate(config, runs, workers, worlds)
    setup = _setup_seconds(runs, worlds, generation, workers or default_workers())
    return config, runs, dataclasses.replace(cost, wall_seconds=cost.wall_seconds + setup, setup_seconds=setup), worlds


def _setup_seconds(runs, worlds, generation, workers):
    """Wall time (s) a sweep spends besides its steps, measured here on the first world of each condition:
    the worlds' generation (``generation``, s: once here, again in the workers), each coverage run's
    coverage mask, and each goal world's shortest path (cached per world in a worker); plus the workers'
    start and the report's plots (:data:`WORKER_START_S`, :data:`PLOTS_S_PER_CONDITION`)."""
    from navbench.metrics.coverage import CoverageGrid
    from navbench.metrics.navigation import shortest_path_length

    tasks = [_task(r) for r in runs]
    goal_worlds = {(r.world.label, r.world.name, r.world_seed) for r, task in zip(runs, tasks) if task == "goal"}
    goal_worlds = {key for key in goal_worlds if worlds[key].goal is not None}
    goal_conditions = {label for label, _, _ in goal_worlds}  # only they compute a shortest path
    coverage_conditions = {r.world.label for r, task in zip(runs, tasks) if task in COVERAGE_TASKS}  # and a mask
    timed, masks = {}, 0.0  # timed: condition -> (mask s, shortest path s)
    for run, task in zip(runs, tasks):
        world = worlds[(run.world.label, run.world.name, run.world_seed)]
        if run.world.label not in timed:
            started = time.perf_counter()
            if run.world.label in coverage_conditions:
                CoverageGrid([world], standoff=run.standoff, duration=run.duration)
            mask = time.perf_counter() - started
            started = time.perf_counter()
            if run.world.label in goal_conditions and world.goal is not None:
                shortest_path_length(world, world.start[:2], world.goal, run.goal_tolerance)
            timed[run.world.label] = (mask, time.perf_counter() - started)
        masks += timed[run.world.label][0] if task in COVERAGE_TASKS else 0.0
    paths = sum(timed[label][1] for label, _, _ in goal_worlds)
    fixed = WORKER_START_S + PLOTS_S_PER_CONDITION * len(timed)  # workers start side by side; plots in the main process
    return fixed + generation * (1 + 1 / workers) + (masks + paths) / workers


def _build_worlds(runs):
    """Generate every world of the expansion once, before any run starts: {(label, name, seed): World}."""
    worlds = {}
    for run in runs:
        key = (run.world.label, run.world.name, run.world_seed)
        if key not in worlds:
            try:
                worlds[key] = run.world.build(run.world_seed)
            except Exception as exc:
                raise ConfigError(f"world {run.world.label!r} (world seed {run.world_seed}): {exc}") from None
    return worlds


def is_grid(config):
    """True for a ``mode: grid`` config (the discrete set-up of the study)."""
    return isinstance(config, GridConfig)


def default_out(config, quick):
    return Path("results") / (f"{config.name}-quick" if quick else config.name)


def provenance():
    """Which software stack and machine produced a table."""
    import numpy
    import pymunk
    import shapely

    import navbench
    from navbench.metrics import METRICS_VERSION

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                                cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "navbench": navbench.__version__, "metrics_version": METRICS_VERSION, "git_commit": commit, "python": platform.python_version(),
        "numpy": numpy.__version__, "pymunk": pymunk.version, "shapely": shapely.__version__,
        "geos": shapely.geos_version_string, "pandas": pd.__version__,
        "cpu": platform.processor() or platform.machine(), "machine": platform.machine(),
        "system": platform.system(),
    }


def _prepare_folder(out, config, resume, overwrite):
    """Claim the output folder (see :mod:`navbench.sweep.folder`): returns (folder, its lock)."""
    out = Path(out)

    def check_resume(folder):
        if not (folder / "manifest.json").exists():
            raise SweepError(f"{folder}: no manifest.json here, nothing to resume")
        old_hash = read_manifest(folder).get("config_hash")
        if old_hash != config.hash:
            raise SweepError(f"{folder}: the config changed since this sweep started "
                             f"(hash {old_hash} -> {config.hash}); use --overwrite or another --out")

    return out, claim(out, resume, overwrite, check_resume)


class Interrupted(KeyboardInterrupt):
    """A sweep stopped by a signal other than SIGINT (SIGTERM, SIGHUP): ends as Ctrl-C does."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)  #: raise :class:`Interrupted` during a sweep


@contextlib.contextmanager
def _signals(handler, signals):
    """Install ``handler`` for ``signals`` within (main thread only; elsewhere Python cannot)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


class _Manifest:
    """The manifest of one sweep in a folder: config, status, counts, executor, timing, provenance."""

    def __init__(self, out, config, quick, executor, counts, started):
        self.out, self.config, self.quick, self.executor, self.counts = out, config, quick, executor, counts
        self.started = started  # time.perf_counter() at the sweep's start
        self.robot_seconds = 0.0  # simulated by the runs computed here

    def write(self, status, error=None):
        wall = time.perf_counter() - self.started
        doc = {
            "config": self.config.resolved, "config_hash": self.config.hash, "config_file": self.config.source,
            "quick": self.quick, "status": status, "counts": self.counts, "executor": self.executor,
            "timing": {"wall_s": wall, "runs_per_s": self.counts["computed"] / wall,  # runs computed here
                       "robot_s_per_wall_s": self.robot_seconds / wall},  # simulated robot-seconds
            "provenance": provenance(),
        }
        if error:
            doc["error"] = error
        atomic_write(self.out / "manifest.json", lambda tmp: Path(tmp).write_text(json.dumps(doc, indent=1)))


def read_manifest(out):
    """A sweep folder's manifest.json as a dict; :class:`SweepError` if it is unreadable or corrupt."""
    try:
        doc = json.loads((Path(out) / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:  # ValueError: bad JSON or bad UTF-8
        raise SweepError(f"{Path(out) / 'manifest.json'}: unreadable or corrupt ({exc})") from None
    if not isinstance(doc, dict):
        raise SweepError(f"{Path(out) / 'manifest.json'}: corrupt (not a JSON object)")
    return doc


def read_table(path):
    """A stored Parquet table; :class:`SweepError` naming it if it is missing, truncated or corrupt."""
    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        reason = (str(exc).splitlines() or [""])[0]
        raise SweepError(f"{path}: unreadable or corrupt table ({reason})") from None


def check_table(path):
    """Read a stored Parquet table's footer (its schema and row groups) without its data, so that a
    missing or truncated table fails before anything is written; :class:`SweepError` as read_table."""
    import pyarrow.parquet as pq

    try:
        pq.ParquetFile(path).close()
    except (OSError, ValueError) as exc:
        reason = (str(exc).splitlines() or [""])[0]
        raise SweepError(f"{path}: unreadable or corrupt table ({reason})") from None


def _previous_status(out):
    """The status the manifest in ``out`` records (None if there is none or it is unreadable)."""
    try:
        return read_manifest(out).get("status")
    except SweepError:
        return None


def run_sweep(config_path, out=None, workers=None, resume=False, overwrite=False, quick=False, force=False,
              executor="local", scheduler=None, progress=True, log=print):
    """Run a sweep; returns (counts dict, output folder). Raises ConfigError/SweepError for bad input.

    The output folder is locked for the whole sweep (:mod:`navbench.sweep.folder`). SIGTERM and SIGHUP
    raise :class:`Interrupted` (a KeyboardInterrupt, as Ctrl-C raises): on any end the workers are
    stopped and the manifest records the status ("interrupted" or "failed") before the error goes on.
    """
    started = time.perf_counter()
    config, runs, cost, worlds = check(config_path, quick=quick, workers=workers)
    if isinstance(config, SuiteConfig):
        if cost.wall_seconds > MAX_HOURS * 3600 and not force:
            raise SweepError(f"{config.source}: estimated {_duration(cost.wall_seconds)} (over {MAX_HOURS:g} h); "
                             "pass --force to run it anyway")
        base = Path(out or default_out(config, quick))
        totals = {"runs": 0, "computed": 0, "reused": 0, "failed": 0}
        for part in config.parts:
            counts, _ = run_sweep(part, out=base / part.name, workers=workers, resume=resume, overwrite=overwrite,
                                  quick=quick, force=True, executor=executor, scheduler=scheduler,
                                  progress=progress, log=log)
            totals = {k: totals[k] + counts[k] for k in totals}
        return totals, base
    if is_grid(config):
        from navbench.sweep.grid_sweep import run_grid_sweep

        out, held = _prepare_folder(out or default_out(config, quick), config, resume, overwrite)
        with held:
            return run_grid_sweep(config, out, quick, log=log), out
    if cost.wall_seconds > MAX_HOURS * 3600 and not force:
        raise SweepError(f"{config.source}: estimated {_duration(cost.wall_seconds)} (over {MAX_HOURS:g} h); "
                         "pass --force to run it anyway")
    if executor not in EXECUTORS:
        raise SweepError(f"unknown executor {executor!r} (one of {', '.join(EXECUTORS)})")
    try:
        pool = EXECUTORS[executor](workers, scheduler=scheduler) if executor == "dask" else EXECUTORS[executor](workers)
    except ExecutorError as exc:
        raise SweepError(str(exc)) from None
    out, held = _prepare_folder(out or default_out(config, quick), config, resume, overwrite)
    with held:
        return _run_locked(config, runs, worlds, out, pool, quick, progress, log, started), out


def _run_locked(config, runs, worlds, out, pool, quick, progress, log, started):
    """The sweep proper, in its claimed and locked folder ``out``; returns the counts. ``started``:
    ``time.perf_counter()`` when the sweep began (its set-up counts in the manifest's wall time)."""
    store = RunStore(out)
    store.ensure()
    (out / "worlds").mkdir(exist_ok=True)
    for world in worlds.values():  # so reports and plots need no re-generation
        target = out / "worlds" / f"{world.hash}.geojson"
        if not target.exists():
            atomic_write(target, lambda tmp, w=world: w.to_geojson(tmp))
    done = store.finished()
    todo = [r for r in runs if done.get(r.run_id) != "ok"]
    counts = {"runs": len(runs), "computed": 0, "reused": len(runs) - len(todo), "failed": 0}
    if _previous_status(out) == "running":  # we hold the lock: nobody runs here, the last sweep was killed
        log(f"note: {out}: the last sweep here was killed while running; resuming from its finished runs")
    manifest = _Manifest(out, config, quick, {"name": pool.name, "workers": pool.workers}, counts, started)
    manifest.write("running")
    log(f"navbench sweep {config.name}: {len(runs)} runs ({counts['reused']} reused), "
        f"{pool.workers} workers -> {out}")
    fn = functools.partial(run_batch, trajectory_hz=config.trajectory_hz, coverage_every=config.coverage_every)
    sizes = run_sizes(todo, worlds, config.trajectory_hz)
    bar = _progress(len(runs), counts["reused"], progress)
    try:
        with _signals(_raise_interrupted, STOP_SIGNALS):
            with contextlib.closing(pool.map(fn, make_batches(todo, workers=pool.workers, run_bytes=sizes))) as results:
                for records in results:  # leaving the loop any way closes the map, which stops the workers
                    for rec in records:
                        store.save(rec)
                        counts["computed"] += 1
                        manifest.robot_seconds += rec.row.get("sim_time_s") or 0.0
                    bar.update(len(records))
            bar.close()
            rows = write_tables(out, store, [r.run_id for r in runs])
            counts["failed"] = sum(row["status"] != "ok" for row in rows)
            report(out, log=log, pool=pool if pool.name == "local" else None)  # workers that share our disk
            manifest.write("complete")
    except BaseException as exc:
        with _signals(signal.SIG_IGN, (signal.SIGINT,) + STOP_SIGNALS):  # the user asked to stop: record it
            bar.close()
            stopped = isinstance(exc, KeyboardInterrupt)
            manifest.write("interrupted" if stopped else "failed",
                           error=None if stopped else f"{type(exc).__name__}: {exc}".splitlines()[0][:500])
        raise
    log(f"runs: {counts['computed']} computed, {counts['reused']} reused, {counts['failed']} failed")
    return counts


def _read_trajectories(path, run_ids):
    """The rows of the trajectories table at ``path`` of ``run_ids``, read in batches (one condition's
    at a time: the whole table can be large); a SweepError naming the file if it cannot be read."""
    try:
        return read_series(path, run_ids)
    except (OSError, ValueError) as exc:
        reason = (str(exc).splitlines() or [""])[0]
        raise SweepError(f"{path}: unreadable or corrupt table ({reason})") from None


def _progress(total, initial, enabled):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def report(out, log=print, pool=None):
    """Rebuild summary.csv, paired.csv and the plots from the stored tables, and print the study's tables.
    ``pool``: an executor whose workers draw the plots, a condition each (the same files whatever their
    number; :func:`navbench.sweep.plots.write_plots`); else they are drawn in this process."""
    import io

    from navbench.sweep.summary import paired_table, print_study_tables, summary_table

    out = Path(out)
    runs = read_table(out / "runs.parquet")
    manifest = read_manifest(out) if (out / "manifest.json").exists() else {}
    if manifest.get("config", {}).get("mode") == "grid":
        from navbench.sweep.grid_sweep import grid_summary, grid_table

        summary = grid_summary(runs)
        atomic_write(out / "summary.csv", lambda tmp: summary.to_csv(tmp, index=False))
        log(grid_table(summary).to_string())
        return summary
    stacks = sorted(runs["stack"].dropna().unique()) if "stack" in runs else []
    if len(stacks) > 1:
        log(f"warning: {out}: results of {len(stacks)} different software stacks are mixed here "
            f"({', '.join(stacks)}); tables may not be reproducible bit for bit")
    coverage = read_table(out / "coverage.parquet")  # every input is read or checked before any output
    check_table(out / "trajectories.parquet")
    runs = mask_unmeasured(runs)  # tables written before coverage was measured by task carry it for every run
    if "task" in runs:
        coverage = coverage[coverage["run_id"].isin(runs.loc[runs["task"].isin(COVERAGE_TASKS), "run_id"])]
    summary = summary_table(runs)
    paired = paired_table(runs)
    atomic_write(out / "summary.csv", lambda tmp: summary.to_csv(tmp, index=False))
    atomic_write(out / "paired.csv", lambda tmp: paired.to_csv(tmp, index=False))
    from navbench.sweep.plots import write_plots

    write_plots(out, runs, coverage, functools.partial(_read_trajectories, out / "trajectories.parquet"), pool)
    buf = io.StringIO()
    tasks = runs[runs["status"] == "ok"].groupby("condition")["task"].agg(lambda t: set(t.dropna())).to_dict()
    print_study_tables(summary, file=buf, tasks=tasks)
    if buf.getvalue():
        log(buf.getvalue().rstrip())
    return summary
