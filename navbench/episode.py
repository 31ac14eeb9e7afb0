"""The episode loop: steps worlds, asks controllers, feeds metrics.

``run_episodes(episodes)`` runs any mix of algorithms, worlds and durations.
Episodes that need the same sensors share one batch engine; within a batch,
robots are grouped by controller, all step in lockstep, and finished worlds
drop out. A run's result never depends on its batch-mates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from types import MappingProxyType
from dataclasses import dataclass, field, replace

import numpy as np

from navbench.algorithms import registry
from navbench.algorithms.base import INPUTS, TASKS
from navbench.metrics.coverage import (COVERAGE_TASKS, RESOLUTION, THRESHOLDS, TILE_ROWS, TILE_WORDS, CoverageGrid,
                                       grid_shape)
from navbench.metrics.motion import MotionMetrics
from navbench.metrics.navigation import barn_score, shortest_path_length, spl
from navbench.metrics.tasks import line_scores, wall_score
from navbench.world import epuck
from navbench.world.noise import Streams
from navbench.world.sensors import SensorConfig
from navbench.world.sim import PHYSICS, Simulation


MAX_SEED = 2**63 - 1  #: seeds are stored as int64 in the tables

#: worlds in one engine batch at most (:func:`run_episodes`, sweeps); where a batch's memory allows it,
#: bigger batches step more robot-steps per second (``navbench bench`` scenario 6, docs/speed.md)
MAX_BATCH = 1024
#: bytes of run-sized state one batch may hold (:func:`run_bytes`): a sweep worker's budget of 500 MB less
#: its own 180 MB (the engine, pandas and pyarrow imported, one small run done: measured)
BATCH_MEMORY = 300 * 2**20
BYTES_PER_SEGMENT = 2_000  #: engine state per wall edge (pymunk shapes, ray-cast arrays), an upper estimate
BYTES_PER_RUN = 300_000  #: engine, sensor and metric state of a run beside its coverage tiles (measured: 0.30 MB per
#: world added to a batch of 5 m rooms, a few coverage tiles included: an upper estimate without them)
BYTES_PER_SAMPLE = 96  #: a recorded trajectory sample, kept twice while a run's rows are assembled
_TILE_BYTES = TILE_ROWS * TILE_WORDS * 8  # one coverage tile
_TILE_SIDE = TILE_ROWS * RESOLUTION  # m


def run_bytes(world, duration, trajectory_hz=10.0, coverage=True):
    """An upper estimate of the memory one run of ``world`` for ``duration`` s holds, bytes.

    A run that measures ``coverage`` (its task is in :data:`COVERAGE_TASKS`) has a coverage grid, which
    allocates a tile where the body first reaches it, so the run holds at most the tiles its body can
    reach in ``duration`` at top speed (every tile of a 5 m room in an hour), twice over while the
    grid's tile pool grows; every run holds the world's edges, its fixed state and its trajectory
    (recorded at ``trajectory_hz``). The reached tiles lie within R = body radius + the tile's
    diagonal of a path of length L, so they number at most (2 R L + pi R^2) / side^2.
    """
    samples = trajectory_hz * duration + 2
    fixed = len(world.segments) * BYTES_PER_SEGMENT + BYTES_PER_RUN + samples * BYTES_PER_SAMPLE
    if not coverage:
        return fixed
    rows, cols = grid_shape(world.bounds)
    every_tile = -(-rows // TILE_ROWS) * -(-cols // (64 * TILE_WORDS))
    path = epuck.MAX_WHEEL_SPEED * epuck.WHEEL_RADIUS * duration  # m
    near = epuck.BODY_RADIUS + math.sqrt(2) * _TILE_SIDE  # m
    tiles = min(every_tile, math.ceil((2 * near * path + math.pi * near**2) / _TILE_SIDE**2))
    return 2 * tiles * _TILE_BYTES + fixed


class EpisodeError(ValueError):
    """An episode that cannot run as specified; the message says why."""


@dataclass(frozen=True)
class Episode:
    """One run: an algorithm with parameters in a world, for a duration.

    algorithm : registered name or ``package.module:Class``
    params : controller parameters (validated against its Params)
    world : :class:`navbench.world.World`
    seed : episode seed (sensor noise, controller randomness)
    duration : s of simulated time at most
    task : goal, coverage, line, wall, avoid or none; None: the algorithm's default
    goal_tolerance : m, a goal task ends within this distance of the goal
    standoff : m, the coverage denominator's stand-off from solids
    noise : sensor and odometry noise on (the Webots levels)
    trajectory_hz : rate of the recorded trajectory
    sensors : overrides of :class:`navbench.world.sensors.SensorConfig` noise settings
        (e.g. ``{"odometry_noise": 0.05}``); the sensors themselves follow the controller
    dt : control step, s (Webots e-puck: 0.032)
    physics : ``"pymunk"`` (rigid bodies, the default) or ``"kinematic"`` (pure NumPy, for very
        large batches: see :mod:`navbench.world.kinematic`)
    """

    algorithm: str
    world: object
    params: dict = field(default_factory=dict)
    seed: int = 0
    duration: float = 600.0
    task: str | None = None
    goal_tolerance: float = 0.05
    standoff: float = 0.02
    noise: bool = True
    trajectory_hz: float = 10.0
    sensors: dict = field(default_factory=dict)
    dt: float = epuck.CONTROL_STEP
    physics: str = "pymunk"


SENSOR_OVERRIDES = ("ir_noise", "ground_noise", "lidar_noise", "encoder_resolution", "odometry_noise",
                    "ground_spot")


@dataclass
class Result:
    """What a run produced: scalar metrics, the decimated trajectory, contact onsets."""

    episode: Episode
    metrics: dict
    trajectory: np.ndarray  # (T, 4) rows t, x, y, theta
    contacts: np.ndarray  # (K,) onset times, s
    coverage_curve: np.ndarray  # (T, 2) rows t, coverage (sampled with the trajectory); (0, 2) if not measured


def _controller_class(episode):
    return registry.get(episode.algorithm)


def _task(episode, cls):
    task = episode.task or cls.task
    if task not in TASKS:
        raise EpisodeError(f"unknown task {task!r} (one of {', '.join(TASKS)})")
    if task == "goal" and episode.world.goal is None:
        raise EpisodeError(f"task 'goal' needs a world with a goal ({episode.world.name} has none)")
    return task


def _check_episode(episode):
    """Refuse a seed the tables cannot store and a world whose start or goal cannot be used."""
    seed = episode.seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise EpisodeError(f"seed must be an integer in [0, 2**63 - 1], got {seed!r}")
    problem = episode.world.start_problem() or episode.world.goal_problem()
    if problem:
        raise EpisodeError(f"world {episode.world.name}: {problem}")


def _sensor_config(controller, noise, overrides=None):
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(SENSOR_OVERRIDES))
    if unknown:
        raise EpisodeError(f"unknown sensor setting {unknown[0]!r} (one of {', '.join(SENSOR_OVERRIDES)})")
    settings = {"ir": False, "ground": False, "lidar": False, **overrides, **controller.sensor_settings()}
    try:
        return SensorConfig(noise=noise, **settings)
    except (TypeError, ValueError) as exc:
        raise EpisodeError(str(exc)) from None


def run_episodes(episodes, dt=None, frames=None, memory=BATCH_MEMORY):
    """Run episodes; returns one :class:`Result` per episode, in order.

    Episodes that compute the same sensors at the same step on the same physics share engine
    batches of at most :data:`MAX_BATCH` worlds and ``memory`` bytes of :func:`run_bytes` (None: no
    limit), one batch after another.
    ``dt`` (s), if given, replaces every episode's own control step. ``frames``:
    {episode index: frame hook}, e.g. :class:`navbench.animate.FrameRecorder`: the loop
    calls ``hook.begin(sensor config)`` first, then ``hook.capture(step, obs, coverage,
    row)`` at the hook's ``next_step`` (-1: no more) and at the episode's end (which may be
    the step it just captured); ``coverage.world_grid(row, factor)`` is that of
    :meth:`CoverageGrid.world_grid`, None for a run whose task measures no coverage.
    """
    if dt is not None:
        episodes = [replace(ep, dt=dt) for ep in episodes]
    prepared = []
    for ep in episodes:
        if ep.physics not in PHYSICS:
            raise EpisodeError(f"unknown physics {ep.physics!r} (one of {', '.join(PHYSICS)})")
        _check_episode(ep)
        cls = _controller_class(ep)
        _check_inputs(cls)
        controller = cls(ep.params)
        prepared.append((ep, cls, controller, _task(ep, cls), _sensor_config(controller, ep.noise, ep.sensors)))
    results = [None] * len(prepared)
    batches = {}  # episodes that compute the same sensors at the same step with the same physics
    for i, item in enumerate(prepared):
        batches.setdefault((item[4], float(item[0].dt), item[0].physics), []).append(i)
    sizes = [run_bytes(ep.world, ep.duration, ep.trajectory_hz, task in COVERAGE_TASKS) for ep, _, _, task, _ in prepared]
    for (config, step, physics), group in batches.items():
        rank = {}  # each controller's members side by side, so that their rows are slices of the batch
        group.sort(key=lambda i: rank.setdefault(_group_key(prepared[i]), len(rank)))
        for idx in _pack(group, sizes, memory, MAX_BATCH):  # batches that fit in memory (a run's result does not depend on them)
            hooks = {pos: frames[i] for pos, i in enumerate(idx) if frames and i in frames}
            for i, res in zip(idx, _run_batch([prepared[i] for i in idx], config, step, physics, hooks)):
                results[i] = res
    return results


def _pack(idx, sizes, memory, most):
    """``idx`` (list) cut in order into batches of at most ``most`` episodes whose ``sizes`` (bytes, by
    episode index) sum to at most ``memory`` (None: no limit; a batch holds one episode at least)."""
    batches, used = [[]], 0
    for i in idx:
        if batches[-1] and (len(batches[-1]) == most or (memory is not None and used + sizes[i] > memory)):
            batches.append([])
            used = 0
        batches[-1].append(i)
        used += sizes[i]
    return batches


def run_episode(episode, dt=None, frames=None):
    """Run one episode (a batch of one); ``frames``: a frame hook (see :func:`run_episodes`)."""
    return run_episodes([episode], dt, None if frames is None else {0: frames})[0]


def _run_batch(items, config, dt, physics, hooks=None):
    worlds = [it[0].world for it in items]
    with Simulation(worlds, seeds=[it[0].seed for it in items], sensors=config, dt=dt, physics=physics) as sim:
        return _run_simulation(items, sim, dt, hooks)


def _run_simulation(items, sim, dt, hooks=None):
    episodes = [it[0] for it in items]
    worlds = [ep.world for ep in episodes]
    n = len(items)
    steps = np.array([max(1, int(round(ep.duration / dt))) for ep in episodes])
    goals = _read_only(np.array([w.goal if w.goal is not None else (np.nan, np.nan) for w in worlds], dtype=float))
    starts = _read_only(np.array([w.start for w in worlds], dtype=float))
    is_goal_task = np.array([it[3] == "goal" for it in items])
    groups = _groups(items)
    may_finish = is_goal_task | _finishes_when_done(items)  # runs that can end before their time is up
    any_may_finish = bool(may_finish.any())
    obs = _extend(sim.observe(), sim, starts, goals)
    controller_rng = Streams((w.hash, w.params.get("seed"), ep.seed) for w, ep in zip(worlds, episodes))
    for key, (controller, members) in groups.items():
        controller.reset(_reset_observation(controller, obs, members, worlds),
                         controller_rng.subset(np.arange(n)[members]))
    motion = MotionMetrics(obs["pose"], goals, np.array([ep.goal_tolerance for ep in episodes]), dt)
    coverage = _BatchCoverage(items, obs["pose"])
    cov_times = _CoverageTimes(n)
    failed = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)  # the controllers' done flags
    done_step = np.full(n, -1)
    end_step = np.full(n, -1)
    recorder = _Recorder(episodes, dt)
    recorder.sample(0, obs["pose"], coverage.fraction, np.ones(n, dtype=bool))
    moves = _CoverageMoves(coverage, obs["pose"], coverage_block(n), cov_times, recorder, dt)
    active = np.ones(n, dtype=bool)
    n_active, next_end = n, int(steps.min())  # robots still running; the first step at which one ends
    whole = len(groups) == 1 and _is_whole(next(iter(groups.values()))[1], n)  # one controller drives all
    checked = {}  # each controller's last checked output signature (type, shape)
    live = dict.fromkeys(groups, True)  # groups with a running member (the others no longer act)
    hooks = hooks or {}
    for hook in hooks.values():
        hook.begin(sim.config)
    next_frame = _frames(hooks, 0, obs, coverage)  # the next step a hook is due at (-1: none)
    start_wall = time.perf_counter()
    k = 0
    while n_active:
        wheels = None
        for key, (controller, members) in groups.items():
            if not live[key]:  # every member has ended: its rows stay still (wheels 0, not moved)
                continue
            w, f = controller.act(_subset(obs, members))
            signature = (type(w), getattr(w, "shape", None))
            if checked.get(key) != signature or signature[1] is None:  # once per output shape (lists: each step)
                _check_wheels(controller, w, _count(members, n))
                checked[key] = signature
            if whole and np.shape(w) == (n, 2):  # one controller for all: its own array, as it is
                wheels = w
            else:
                wheels = np.zeros((n, 2)) if wheels is None else wheels
                wheels[members] = w  # (any shape that broadcasts to its rows)
            f = np.asarray(f, dtype=bool)
            if np.count_nonzero(f):  # rarely: most controllers never fail (count_nonzero: the cheapest any)
                failed[members] |= f & active[members]
            if controller.reports_done and np.count_nonzero(controller.done):
                newly = np.asarray(controller.done, dtype=bool) & active[members] & ~done[members]
                done_step[members] = np.where(newly, k, done_step[members])
                done[members] |= newly
        old = obs["pose"]
        moving = None if n_active == n else active  # None: every world, the engine's fast path
        try:
            obs = _extend(sim.step(wheels, moving), sim, starts, goals)
        except ValueError as exc:  # the engine refuses non-finite wheel speeds: name who sent them
            raise EpisodeError(f"{_senders(groups, wheels)}: {exc}") from None
        k += 1
        t = k * dt
        motion.update(old, obs["pose"], obs["contact"], t, moving)
        recorder.sample(k, obs["pose"], moves.later, active)  # None: its coverage comes with the block's
        moves.add(obs["pose"], moving, active)
        if k == next_frame:
            moves.flush()
            next_frame = _frames(hooks, k, obs, coverage)
        if k < next_end and not any_may_finish:  # nobody's time is up, and no run can end early
            continue
        ended = k >= steps
        if any_may_finish:
            ended |= may_finish & np.where(is_goal_task, motion.arrived | failed, done)
        ending = active & ended
        if np.count_nonzero(ending):
            moves.flush()
            end_step[ending] = k
            recorder.finish(ending, k, obs["pose"], coverage.fraction)
            next_frame = _frames(hooks, k, obs, coverage, ending) if hooks else next_frame
            active &= ~ending
            n_active = int(active.sum())
            next_end = int(steps[active].min()) if n_active else k
            live = {key: bool(active[members].any()) for key, (_, members) in groups.items()}
    wall = time.perf_counter() - start_wall
    shortest = [_shortest(ep.world, ep.goal_tolerance) if it[3] == "goal" else math.nan
                for ep, it in zip(episodes, items)]
    return [
        _result(items[b], b, end_step[b] * dt, obs["pose"][b], motion, coverage, cov_times.times[b], failed[b],
                done_step[b] * dt if done[b] else math.nan, recorder, wall / n, shortest[b])
        for b in range(n)
    ]


def _frames(hooks, k, obs, coverage, ended=None):
    """Call the hooks (by batch row) due at step ``k``, or every hook of a row that ``ended`` (B,) here
    (once: an ended hook is dropped); returns the next step a hook is due at, -1 for none."""
    for b, hook in list(hooks.items()):
        last = ended is not None and ended[b]
        if hook.next_step == k or last:
            hook.capture(k, obs, coverage, b)
        if last:
            del hooks[b]
    due = [h.next_step for h in hooks.values() if h.next_step >= 0]
    return min(due) if due else -1


def _shortest(world, tolerance):
    """The body's shortest feasible path (m) from the start to within ``tolerance`` (m) of the goal;
    NaN without a goal or out of reach (cached by world and tolerance in :mod:`navbench.world.paths`)."""
    if world.goal is None:
        return math.nan
    return shortest_path_length(world, world.start[:2], world.goal, tolerance)


def _count(members, n):
    """How many robots ``members`` (a slice of a batch of ``n`` or an index array) names."""
    return len(range(*members.indices(n))) if isinstance(members, slice) else len(members)


def _check_wheels(controller, wheels, rows):
    """Refuse a controller output that is not numbers of shape (rows, 2) or broadcasting to it."""
    name = getattr(controller, "name", type(controller).__name__)
    try:
        shape = np.shape(np.asarray(wheels, dtype=float))
    except (TypeError, ValueError):
        raise EpisodeError(f"controller {name!r} returned wheel speeds that are not numbers: {wheels!r:.60}") from None
    try:
        ok = np.broadcast_shapes(shape, (rows, 2)) == (rows, 2)
    except ValueError:
        ok = False
    if not ok:
        raise EpisodeError(f"controller {name!r} returned wheel speeds of shape {shape} for {rows} robots: "
                           f"expected ({rows}, 2) or a shape that broadcasts to it")


def _senders(groups, wheels):
    """The controllers whose rows of ``wheels`` (B, 2) are not finite, named for an error message."""
    bad = ~np.isfinite(np.asarray(wheels, dtype=float)).all(axis=1)
    names = [getattr(c, "name", type(c).__name__) for c, members in groups.values() if bad[members].any()]
    return "controller " + ", ".join(repr(n) for n in names) if names else "the controllers"


def _read_only(array):
    array.flags.writeable = False
    return array


def _check_inputs(cls):
    """Refuse a controller class that declares an input the loop does not provide."""
    unknown = sorted(set(cls.inputs) - set(INPUTS))
    if unknown:
        raise EpisodeError(f"controller {cls.name!r} declares unknown input {unknown[0]!r} "
                           f"(one of {', '.join(INPUTS)})")


def _reset_observation(controller, obs, members, worlds):
    """The observation of ``members`` at reset, with the inputs the controller declares (only those)."""
    rows = _subset(obs, members)
    if "known_world" not in controller.inputs:
        return rows
    return {**rows, "known_world": tuple(worlds[i] for i in np.arange(len(worlds))[members])}


def _finishes_when_done(items):
    """(B,) bool: coverage runs whose controller reports ``done`` (they end when it is set)."""
    return np.array([it[3] == "coverage" and it[1].reports_done for it in items], dtype=bool)


def _group_key(item):
    """Episodes with the same key share one controller: (controller class, its parameters)."""
    _, cls, controller, _, _ = item
    return cls, tuple(sorted(controller.params.to_dict().items()))


def _groups(items):
    """Controllers by (algorithm, params): {key: (controller, members)}, members a slice of the
    batch where they are side by side (as :func:`run_episodes` orders them), else an index array."""
    groups = {}
    for b, item in enumerate(items):
        key = _group_key(item)
        if key not in groups:
            groups[key] = (item[2], [])
        groups[key][1].append(b)
    return {k: (c, _as_slice(np.array(m))) for k, (c, m) in groups.items()}


def _as_slice(members):
    """``members`` (sorted, unique indices) as a slice if they are consecutive."""
    if members[-1] - members[0] + 1 == len(members):
        return slice(int(members[0]), int(members[-1]) + 1)
    return members


def _extend(obs, sim, starts, goals):
    """The engine's fresh observation ``obs`` with the episode's keys, its arrays made read-only:
    no controller can change a metric's input or another controller's."""
    for v in obs.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)  # half the cost of flags.writeable = False
    obs["step"] = sim.step_count
    obs["dt"] = sim.dt
    obs["start"] = starts
    obs["goal"] = goals
    return obs


def _subset(obs, members):
    """The observation rows of ``members`` (a slice or sorted unique indices), read-only; a read-only
    view of the observation itself when they are the whole batch."""
    return MappingProxyType(obs) if _is_whole(members, len(obs["pose"])) else _Rows(obs, members)


def _is_whole(members, n):
    """``members`` (a slice or sorted unique indices) name every robot of a batch of ``n``."""
    return members == slice(0, n) if isinstance(members, slice) else len(members) == n


class _Rows(Mapping):
    """A read-only observation of some robots: each array is cut to their rows when first read
    (a view when the members are a slice)."""

    def __init__(self, obs, members):
        self._obs, self._members, self._cut = obs, members, {}

    def __getitem__(self, key):
        if key not in self._cut:
            v = self._obs[key]
            self._cut[key] = v[self._members] if isinstance(v, np.ndarray) and v.ndim >= 1 else v
        return self._cut[key]

    def __iter__(self):
        return iter(self._obs)

    def __len__(self):
        return len(self._obs)


def coverage_block(batch):
    """How many control steps the episode loop hands the coverage grid at once for ``batch`` robots:
    32 for one (a step of one robot costs the grid's NumPy calls, which a block shares), fewer for
    larger batches, whose cost is in the data (measured: benchmarks/coverage_kernel.py), yet at least
    512 // batch up to 8 (8 for 33-64 robots, 4 for 128): a block's work per row of its window (the
    row's words, tiles and masks' set-up) is shared by its moves too, and since each robot's rows are
    its own (2026-12-18, kern2) a longer block no longer widens every robot's rows. The same kernel in
    lockstep, process time, 2026-12-18 09:59-10:03 UTC, load 1.0-2.4, blocks of 8 / of 6: 64 robots
    0.96-1.005 fresh, 0.95-0.97 late (4 runs), 37 robots 0.95-0.96 / 0.92-0.94, 47 robots 0.97 / 0.98;
    128 robots 4 / 3 0.92-0.93 / 0.93-0.96; 160 robots 3 / 2 0.89 / 0.89; 224 robots 2 / 1 0.74 / 0.71."""
    return max(1, min(32, 256 // max(batch, 1)), min(8, 512 // max(batch, 1)))


class _BatchCoverage:
    """The coverage of a batch's B runs: a :class:`CoverageGrid` of the worlds of the runs whose task
    measures coverage (:data:`COVERAGE_TASKS`), none if no run's does; each reading is (B,) or
    (..., B), NaN for the runs that measure none. ``pose`` (B, 3): the start poses, marked."""

    def __init__(self, items, pose):
        self.n = len(items)
        self.rows = np.flatnonzero([it[3] in COVERAGE_TASKS for it in items])  # batch rows with a grid
        self._every = len(self.rows) == self.n
        self._grid_row = {int(b): j for j, b in enumerate(self.rows)}
        self.grid = None
        if len(self.rows):
            self.grid = CoverageGrid([items[b][0].world for b in self.rows],
                                     standoff=np.array([items[b][0].standoff for b in self.rows]),
                                     duration=[items[b][0].duration for b in self.rows])
            start = pose[self.rows, :2]
            self.grid.update(start, start)

    def _batch(self, values):
        """(..., B) from the measured runs' ``values`` (..., M), NaN for the others."""
        if self._every:
            return values
        out = np.full(values.shape[:-1] + (self.n,), np.nan)
        out[..., self.rows] = values
        return out

    @property
    def fraction(self):
        """(B,) covered share of each run's coverable samples."""
        return np.full(self.n, np.nan) if self.grid is None else self._batch(self.grid.fraction)

    @property
    def redundancy(self):
        """(B,) swept samples with repeats over covered ones, minus one."""
        return np.full(self.n, np.nan) if self.grid is None else self._batch(self.grid.redundancy)

    def steps(self, poses, moving):
        """Mark the moves between consecutive ``poses`` (N + 1, B, 2) m of the ``moving`` (B,; None: all)
        robots; returns (N, B) each move's coverage after it."""
        if self.grid is None:
            return np.full((len(poses) - 1, self.n), np.nan)
        if not self._every:
            poses = poses[:, self.rows]
            moving = None if moving is None else moving[self.rows]
        before = self.grid.count.copy()
        new = self.grid.update_steps(poses, moving)
        return self._batch(self.grid.share(before + np.cumsum(new, axis=0)))

    def world_grid(self, b, factor=1):
        """(coverable, covered) of run ``b`` (:meth:`CoverageGrid.world_grid`); None if it measures no coverage."""
        j = self._grid_row.get(b)
        return None if j is None else self.grid.world_grid(j, factor)


class _CoverageMoves:
    """The episode loop's moves, handed to ``coverage`` (a :class:`_BatchCoverage`) ``block`` steps at a time.

    The covered samples and every reading of them are those of updating each step: a block's
    per-step counts give each step's coverage, which reaches ``cov_times`` (each step's time) and
    the ``recorder``'s snapshots of those steps; the loop flushes before anything else reads the
    grid (hooks, ends) and a block never spans a change of the moving robots. Without a grid it holds
    nothing: ``later``, the coverage the loop records at a step, is then NaN (B,) at once, else None
    (given at the flush).
    """

    def __init__(self, coverage, pose, block, cov_times, recorder, dt):
        self.coverage, self.block, self.cov_times, self.recorder, self.dt = coverage, block, cov_times, recorder, dt
        self.later = None if coverage.grid is not None else np.full(len(pose), np.nan)
        self.poses = np.empty((block + 1, len(pose), 2))
        self.poses[0] = pose[:, :2]
        self.first_step, self.size = 0, 0  # the step of poses[0]; moves held
        self.moving = self.active = None  # the block's moving robots (None: all) and running ones

    def add(self, pose, moving, active):
        """The poses (B, 3) after a step of ``moving`` (None: all; the engine's argument), ``active``
        (B,) the robots still running; both as at the block's first step (the loop flushes at ends)."""
        if self.later is not None:  # no grid: nothing to mark
            return
        if not self.size:
            self.moving = None if moving is None else moving.copy()
            self.active = active.copy()
        self.size += 1
        self.poses[self.size] = pose[:, :2]
        if self.size == self.block:
            self.flush()

    def flush(self):
        """Mark the held moves; record each step's coverage."""
        if not self.size:
            return
        m = self.size
        fractions = self.coverage.steps(self.poses[:m + 1], self.moving)  # (m, B) each step's coverage
        for s in range(m):
            self.cov_times.update(fractions[s], (self.first_step + s + 1) * self.dt, self.active)
        self.recorder.fill(self.first_step + 1, fractions)
        self.poses[0] = self.poses[m]
        self.first_step += m
        self.size = 0


class _CoverageTimes:
    """When each of B robots' coverage first reached each of :data:`THRESHOLDS`: ``times`` (B, 12) s,
    NaN until reached. Coverage only grows, so a robot's reached thresholds are a prefix of them,
    and a step only compares each robot's coverage with its next one."""

    def __init__(self, n):
        self.levels = np.array(THRESHOLDS) - 1e-12  # coverage shares that count as reaching each threshold
        self.times = np.full((n, len(self.levels)), np.nan)
        self._next = np.full(n, self.levels[0])  # each robot's next level; inf once it reached all

    def update(self, frac, t, active):
        """Record time ``t`` (s) for the levels that coverage ``frac`` (B,) reaches in ``active`` robots."""
        if not np.count_nonzero(frac >= self._next):  # the common case: nobody reaches a new level
            return
        newly = active[:, None] & np.isnan(self.times) & (frac[:, None] >= self.levels)
        self.times[newly] = t
        self._next = np.append(self.levels, np.inf)[np.count_nonzero(~np.isnan(self.times), axis=1)]


class _Recorder:
    """Decimated trajectories and coverage curves at each episode's rate.

    Each sampling step stores one snapshot of the robots it samples (a few
    array copies, whatever the batch size); :meth:`rows` assembles a robot's
    time series at the end.
    """

    def __init__(self, episodes, dt):
        self.dt = dt
        self.hz = np.array([ep.trajectory_hz for ep in episodes], dtype=float)
        same = len(self.hz) and np.isfinite(self.hz[0]) and (self.hz == self.hz[0]).all()
        self._hz = float(self.hz[0]) if same else None  # one finite rate for all: sampled as one number
        self.last_bin = np.full(len(episodes), -1)
        self.last_k = np.full(len(episodes), -1)
        self._bin = None  # the bin last sampled, with one rate for all
        self.snapshots = []  # (robot indices (M,), rows (M, 5): t, x, y, theta, coverage)
        self._pending = []  # (step, robot indices, rows) whose coverage is not known yet
        self._series = None

    def sample(self, k, poses, frac, active):
        """Snapshot the robots due at step ``k``; ``frac`` (B,) their coverage, None: given later by
        :meth:`fill`."""
        if self._hz is not None:  # the same float operations on one number
            bins = math.floor(k * self.dt * self._hz + 1e-9)
            if bins == self._bin:  # this bin is sampled: every robot then due was stored
                return
            self._bin = bins
        else:
            bins = np.floor(k * self.dt * self.hz + 1e-9).astype(np.int64)
        due = active & (bins > self.last_bin)
        self._store(k, due.nonzero()[0], poses, frac)
        self.last_bin = np.where(due, bins, self.last_bin)

    def finish(self, done, k, poses, frac):
        if np.count_nonzero(done):
            self._store(k, np.flatnonzero(done & (self.last_k != k)), poses, frac)

    def _store(self, k, idx, poses, frac):
        if len(idx) == 0:
            return
        rows = np.empty((len(idx), 5))
        rows[:, 0] = k * self.dt
        rows[:, 1:4] = poses[idx]
        if frac is None:
            self._pending.append((k, idx, rows))
        else:
            rows[:, 4] = frac[idx]
        self.snapshots.append((idx, rows))
        self.last_k[idx] = k

    def fill(self, first_step, fractions):
        """Give the pending snapshots their coverage: ``fractions`` (m, B), steps first_step, first_step + 1, ..."""
        for k, idx, rows in self._pending:
            rows[:, 4] = fractions[k - first_step, idx]
        self._pending = []

    def rows(self, b):
        """(trajectory (T, 4) rows t, x, y, theta; coverage curve (T, 2) rows t, coverage) of robot ``b``."""
        if self._series is None:
            robots = np.concatenate([i for i, _ in self.snapshots] or [np.zeros(0, np.int64)])
            rows = np.concatenate([r for _, r in self.snapshots] or [np.zeros((0, 5))])
            order = np.argsort(robots, kind="stable")  # stable: each robot's rows stay in time order
            bounds = np.searchsorted(robots[order], np.arange(len(self.hz) + 1))
            self._series = (rows[order], bounds)
        rows, bounds = self._series
        mine = rows[bounds[b] : bounds[b + 1]]
        return mine[:, :4].copy(), mine[:, [0, 4]].copy()


def _result(item, b, sim_time, pose, motion, coverage, t_cov, failed, done_time, recorder, wall, shortest):
    ep, cls, controller, task, _ = item
    reached = not math.isnan(motion.time_to_goal[b])
    success = None
    if task == "goal":
        success = bool(reached)
    clean = None if success is None else bool(success and not motion.onsets[b])  # reached without a contact
    metrics = {
        "algorithm": cls.name,
        "task": task,
        "sim_time_s": float(sim_time),
        "path_length_m": float(motion.path_length[b]),
        "turning_rad": float(motion.turning[b]),
        "collisions": len(motion.onsets[b]),
        "contact_time_s": float(motion.contact_time[b]),
        "success": success,
        "success_clean": clean,
        "failed_flag": bool(failed),
        "time_to_goal_s": float(motion.time_to_goal[b]),
        "coverage": float(coverage.fraction[b]),
        "redundancy": float(coverage.redundancy[b]),
        "coverage_per_m": float(coverage.fraction[b] / motion.path_length[b]) if motion.path_length[b] > 0 else math.nan,
        "done": not math.isnan(done_time),
        "done_time_s": float(done_time),
        "shortest_path_m": float(shortest),
        "path_ratio": float(motion.path_length[b] / shortest) if shortest > 0 else math.nan,
        "spl": spl(success, shortest, motion.path_length[b]) if task == "goal" else math.nan,
        "barn_score": barn_score(clean, shortest, float(motion.time_to_goal[b])),
        "final_pose": [float(v) for v in pose],
        "episode_wall_s": float(wall),
    }
    for thr, t in zip(THRESHOLDS, t_cov):
        metrics[f"t_cov_{int(round(thr * 100))}"] = float(t)
    trajectory, coverage_curve = recorder.rows(b)
    if task not in COVERAGE_TASKS:  # not measured: no series
        coverage_curve = np.zeros((0, 2))
    elif task == "coverage" and not math.isnan(done_time) and sim_time < ep.duration:  # carried to the duration
        coverage_curve = np.vstack([coverage_curve, [ep.duration, metrics["coverage"]]])
    metrics.update(line_scores(ep.world, trajectory))
    metrics["wall_score"] = wall_score(ep.world, trajectory) if task == "wall" else math.nan
    return Result(
        episode=ep,
        metrics=metrics,
        trajectory=trajectory,
        contacts=np.array(motion.onsets[b], dtype=float),
        coverage_curve=coverage_curve,
    )
