"""Speed benchmarks: whole engine steps, each kernel alone, and a sweep.

``navbench bench [--json]`` runs them. Every figure is a median of several
timed repeats after a warm-up, and every ratio compares figures measured in
the same run (the machine is shared and noisy; single wall-clock figures are
not comparable across runs). The ir-sim comparison lives in ``benchmarks/``.

Scenarios (all sensors at the 32 ms control rate):

1. ``lidar_1``: one e-puck in ``bench_room`` (the ir-sim benchmark's room)
   with a 180-beam 360-degree lidar (1.5 m), the 8 IR and 3 ground sensors
   and the coverage grid, Braitenberg lidar control.
2. ``lidar_64``: the same, 64 worlds in one batch.
3. ``vacuum_64``: the vacuum set-up, 64 worlds: the six coverage methods in the
   three conditions of ``configs/vacuum.yaml`` (empty room, clutter 0.1 and 0.2).
   They read the IR sensors only, so the engine computes IR and the coverage
   grid (sensors nobody reads are not computed; the ground kernel is timed in
   scenarios 1 and 2).
4. ``sweep``: a sweep config run end to end on the pymunk backend (``configs/vacuum.yaml``,
   ``--quick`` by default): wall time, real-time factor, peak memory per worker.
5. kernels: physics, lidar, IR, ground, coverage, controller and RNG alone, at
   batch 1 and 64, each replaying the same steps of scenario 1, 2 or 3's own run.
6. backends: scenario 3 at 64, 256 and 1,024 worlds on the pymunk, the kinematic
   (:mod:`navbench.world.kinematic`) and the hybrid backend (:mod:`navbench.world.hybrid`),
   timed in alternation.
7. the sweep of scenario 4 again on the hybrid backend (the sweeps' default), right after it
   (``--full-sweep``: the whole vacuum sweep on both): its real time per core and its speed-up.
8. ``map``: the pinned 40 m x 40 m building map (:mod:`navbench.bench_maps`): load, each
   further (map, seed) set-up, and a lone lidar+IR step over ``bench_room``'s.

And the controllers (``--no-controllers`` skips them): each goal controller's 64-world step against
``braitenberg_lidar``'s, and each coverage controller beyond the study mix (roomba, bcd, ...) alone in
scenario 3's 64 worlds against scenario 3's own mix (issue 17: within 1.5x per robot-step).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import statistics
import time

import numpy as np

from navbench.algorithms.braitenberg import BraitenbergLidar
from navbench.world import epuck

CONTROL_STEP = epuck.CONTROL_STEP


class FullSensorBraitenberg(BraitenbergLidar):
    """Braitenberg lidar avoidance that also reads the IR and ground sensors (scenarios 1 and 2)."""

    name = "braitenberg_lidar_full"

    def sensor_settings(self):
        return {**super().sensor_settings(), "ir": True, "ground": True}


FULL_SENSOR_ALGORITHM = f"{__name__}:FullSensorBraitenberg"
VACUUM_METHODS = ("random", "zigzag", "spiral", "snake", "spiral_rect", "snake_lanes")


def scenario_episodes(name, n_steps):
    """The episodes of a scenario, ``n_steps`` control steps long.

    ``lidar_<B>`` (B worlds of ``bench_room``), ``vacuum_<B>`` (B worlds of the vacuum mix), and any of them
    with ``_kinematic`` or ``_hybrid`` appended: the same on that physics backend.
    """
    from navbench.episode import Episode
    from navbench.world.scenarios import scenario

    duration = n_steps * CONTROL_STEP
    physics = next((p for p in ("kinematic", "hybrid") if name.endswith("_" + p)), "pymunk")
    family, _, size = name.removesuffix("_" + physics).rpartition("_")
    if family == "lidar" and size.isdigit() and int(size) > 0:
        room = scenario("bench_room")
        return [Episode(FULL_SENSOR_ALGORITHM, room, seed=s, duration=duration, task="coverage", physics=physics)
                for s in range(int(size))]
    if family == "vacuum" and size.isdigit() and int(size) > 0:  # the vacuum sweep's own mix
        n = int(size)
        repeat = 22 if n <= 64 else 8  # world seeds per condition (few for big batches: their set-up is cached)
        return [Episode(VACUUM_METHODS[s % 6], _vacuum_room(s % 3, (s // 3) % repeat), seed=s, duration=duration,
                        task="coverage", physics=physics) for s in range(n)]
    raise ValueError(f"unknown scenario {name!r}")


@functools.lru_cache(maxsize=64)
def _vacuum_room(condition, seed):
    """The vacuum sweep's rooms: 0 the empty room, 1 and 2 random 5 m x 5 m rooms of clutter 0.1 and 0.2."""
    from navbench.world.generate import random_world
    from navbench.world.scenarios import scenario

    if condition == 0:
        return scenario("empty_room")
    return random_world(seed, size=(5.0, 5.0), clutter=0.1 * condition)


def time_episodes(episodes, repeats=3):
    """Median seconds per control step of the episode loop over ``episodes`` (set-up excluded), all in
    one batch (whatever their memory: these short runs need little)."""
    from navbench.episode import run_episodes

    n_steps = int(round(episodes[0].duration / CONTROL_STEP))
    run_episodes(episodes, memory=None)  # warm-up: caches, first-touch memory
    walls = []
    for _ in range(repeats):
        results = run_episodes(episodes, memory=None)
        walls.append(results[0].metrics["episode_wall_s"] * len(results))
    return statistics.median(walls) / n_steps


def scenario_result(name, n_steps, repeats=3):
    """steps/s and robot-steps/s of one scenario."""
    episodes = scenario_episodes(name, n_steps)
    per_step = time_episodes(episodes, repeats)
    return {"batch": len(episodes), "step_ms": per_step * 1e3, "steps_per_s": 1.0 / per_step,
            "robot_steps_per_s": len(episodes) / per_step}


# ---------------------------------------------------------------- kernels


class _Controllers:
    """The controllers of a batch, one per algorithm, acting on their members' rows, with the
    randomness the episode loop gives them (members side by side, as the loop orders them)."""

    def __init__(self, episodes, obs):
        from navbench.algorithms import registry
        from navbench.episode import _as_slice, _reset_observation, _subset
        from navbench.world.noise import Streams

        self._subset = _subset
        self.groups = []
        for name in dict.fromkeys(ep.algorithm for ep in episodes):
            members = np.array([i for i, ep in enumerate(episodes) if ep.algorithm == name])
            streams = Streams((episodes[i].world.hash, episodes[i].world.params.get("seed"), episodes[i].seed)
                              for i in members)
            members = _as_slice(members)
            controller = registry.get(name)({})
            controller.reset(_reset_observation(controller, obs, members, [ep.world for ep in episodes]),
                             streams)
            self.groups.append((controller, members))

    def act(self, obs):
        wheels = np.zeros((len(obs["pose"]), 2))
        for controller, members in self.groups:
            wheels[members] = controller.act(self._subset(obs, members))[0]
        return wheels


class _Recording:
    """A run of scenario ``name`` cut to ``batch`` worlds, ``n_steps`` control steps long, stepped as
    the episode loop steps it: every step's observation, wheel speeds and poses, for kernels to replay."""

    def __init__(self, name, batch, n_steps):
        from navbench.algorithms import registry
        from navbench.episode import _extend, _sensor_config

        episodes = scenario_episodes(name, n_steps)[:batch]
        order = list(dict.fromkeys(ep.algorithm for ep in episodes))  # each algorithm's runs side by side
        self.episodes = sorted(episodes, key=lambda ep: order.index(ep.algorithm))
        self.config = _sensor_config(registry.get(self.episodes[0].algorithm)({}), True)
        self.sim = sim = self.simulation()
        worlds = [ep.world for ep in self.episodes]  # the observation as the loop extends it
        starts = np.array([w.start for w in worlds], dtype=float)
        goals = np.array([w.goal if w.goal is not None else (np.nan, np.nan) for w in worlds], dtype=float)
        self.observations = [_extend(sim.observe(), sim, starts, goals)]
        controllers = _Controllers(self.episodes, self.observations[0])
        self.wheels, self.poses = [], [sim.physics.poses.copy()]
        for _ in range(n_steps):
            self.wheels.append(controllers.act(self.observations[-1]))
            self.observations.append(_extend(sim.step(self.wheels[-1]), sim, starts, goals))
            self.poses.append(sim.physics.poses.copy())

    def simulation(self):
        """A fresh simulation of the recorded worlds at their start."""
        from navbench.world.sim import Simulation

        return Simulation([ep.world for ep in self.episodes], seeds=[ep.seed for ep in self.episodes],
                          sensors=self.config, physics=self.episodes[0].physics)


def _replay_time(setup, replay, repeats):
    """Median seconds of ``replay(setup())`` over ``repeats`` calls, ``setup`` not timed."""
    times = []
    for _ in range(repeats):
        state = setup()
        t0 = time.perf_counter()
        replay(state)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def kernel_times(name, batch, n_steps, repeats=3):
    """Seconds per control step of each kernel of scenario ``name`` at ``batch`` worlds, each kernel
    alone replaying the same ``n_steps`` steps of the scenario's own run (median of ``repeats``).

    Physics steps from the start with the recorded wheel speeds (and must retrace the run), the
    controllers act on the recorded observations from a fresh reset (and must give the recorded wheel
    speeds), the sensors and the coverage grid work at the recorded poses (the grid in the loop's
    blocks of moves), and the RNG draws the noise of the recorded steps; the sensors' noise is drawn
    beforehand.
    """
    from navbench.episode import coverage_block
    from navbench.metrics.coverage import CoverageGrid
    from navbench.world import raycast
    from navbench.world import sensors as sensors_mod
    from navbench.world.noise import normal
    from navbench.world.sim import scaled

    run = _Recording(name, batch, n_steps)
    sim, cfg, poses, obs = run.sim, run.config, run.poses, run.observations
    idx = np.arange(batch)
    geometry, lines, line_world, floor, _ = sim._subset(idx)
    steps = range(1, n_steps + 1)  # the loop observes after each step
    noise = {k: sim._normals.draw(k, idx) for k in steps} if sim._normals is not None else {}
    lidar_keys = sim.streams.keys("lidar") if cfg.lidar else None
    lidar_normals = {k: normal(lidar_keys, k, cfg.lidar_beams) for k in steps} if cfg.lidar else {}
    if cfg.lidar and sim._beam_normals.ahead == 1:  # as the loop gets them: the hits' normals, by flat index
        lidar_normals = {k: z.ravel().__getitem__ for k, z in lidar_normals.items()}
    hits = {k: np.flatnonzero(obs[k]["lidar"] < cfg.lidar_range) for k in steps} if cfg.lidar else {}

    def physics(state):
        for wheels in run.wheels:
            state.step(wheels)
        if not np.array_equal(state.poses, poses[-1]):
            raise RuntimeError("the physics replay did not retrace the recorded run")

    def controller(state):
        for k in range(n_steps):
            if not np.array_equal(state.act(obs[k]), run.wheels[k]):
                raise RuntimeError("the controller replay did not repeat the recorded wheel speeds")

    def ir(_):
        for k in steps:
            sim._ir(idx, poses[k], scaled(noise[k]["ir"], cfg.ir_noise))

    def ground(_):
        for k in steps:
            sim._ground(poses[k], lines, line_world, floor, scaled(noise[k]["ground"], cfg.ground_noise))

    def lidar(fan):
        for k in steps:
            ranges = fan.cast(poses[k][:, :2], poses[k][:, 2])
            sensors_mod.lidar_ranges(ranges, cfg.lidar_range, lidar_normals[k], cfg.lidar_noise)

    def coverage(grid):  # in the episode loop's blocks of moves
        for k in range(0, n_steps, block):
            grid.update_steps(xy[k:min(k + block, n_steps) + 1])

    def rng(streams):
        normals, beam_normals = streams
        for k in steps:
            if normals is not None:
                normals.draw(k, idx)
            if cfg.lidar:
                z = beam_normals.for_step(k, idx)
                if callable(z):  # large batches draw only the beams that hit
                    z(hits[k])

    def nothing():
        return None

    def fresh_streams():  # as a fresh simulation draws them (small batches draw several steps ahead)
        sim = run.simulation()
        return sim._normals, sim._beam_normals

    block, xy = coverage_block(batch), np.array([p[:, :2] for p in poses])

    def first_coverage():
        grid = CoverageGrid(sim.worlds, standoff=np.array([ep.standoff for ep in run.episodes]))
        grid.update(poses[0][:, :2], poses[0][:, :2])
        return grid

    kernels = {
        "physics": (lambda: run.simulation().physics, physics),
        "ir": (nothing, ir),
        **({"ground": (nothing, ground)} if cfg.ground else {}),
        "coverage": (first_coverage, coverage),
        "controller": (lambda: _Controllers(run.episodes, obs[0]), controller),
        "rng": (fresh_streams, rng),
        **({"lidar": (lambda: raycast.FanCaster(geometry, cfg.lidar_beams, cfg.lidar_fov, cfg.lidar_range),
                      lidar)} if cfg.lidar else {}),
    }
    return {k: _replay_time(setup, replay, repeats) / n_steps for k, (setup, replay) in kernels.items()}


#: Figures of ``../shared/performance.md`` for the same work, s per call, by (kernel row, kernel).
PERFORMANCE_NOTES = {
    ("lidar@64", "lidar"): 0.7e-3,  # 64 robots x 180 beams, pre-filtered NumPy
    ("lidar@1", "lidar"): 60e-6,  # "its floor is about 60 us per call"
    ("vacuum@64", "ir"): 0.17e-3,  # IR, 64 robots (the notes' sum of the parts)
    ("vacuum@1", "coverage"): 20e-6,  # one world, the old 1 cm kernel (issue 17: the 1.25 mm one within 1.5x)
    ("vacuum@64", "coverage"): 64 * 1.8e-6,  # 64 worlds, windowed
    ("lidar@64", "rng"): 0.4e-3,  # 64 robots x 3-4 noise streams with numpy Generators
    ("vacuum@64", "physics"): 8 * 4.6 * 35e-6,  # 8 sub-steps of 64 separate spaces (4.6 x one shared space)
    ("vacuum@1", "physics"): 8 * 1.7e-6,  # 8 sub-steps of one space
}


# ---------------------------------------------------------------- sweep


def sweep_result(config_path, quick=True, workers=None, physics=None, keep=None):
    """Run a sweep config with ``navbench sweep`` in a process of its own, into a temporary folder (or
    into the folder ``keep``, emptied first if it is a sweep's): wall time, real-time factor, peak memory
    of that process and of each of its workers. ``physics`` overrides the config's backend (through a
    copy of the config beside it)."""
    import tempfile

    if physics is None:
        return _sweep_result(config_path, quick, workers, keep)
    import yaml

    config_path = os.fspath(config_path)
    with open(config_path) as f:
        doc = yaml.safe_load(f)
    doc["physics"] = physics
    folder = os.path.dirname(os.path.abspath(config_path))  # relative world files still resolve
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", prefix=".bench-", dir=folder) as copy:
        yaml.safe_dump(doc, copy)
        copy.flush()
        res = _sweep_result(copy.name, quick, workers, keep)
    res.update(config=config_path, physics=physics)
    return res


def _sweep_result(config_path, quick, workers, keep=None):
    import json
    import subprocess
    import sys
    import tempfile

    from navbench.sweep import check
    from navbench.sweep.executors import default_workers

    config, runs, cost, _ = check(config_path, quick=quick)
    n_workers = int(workers or default_workers())
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sweep") if keep is None else os.fspath(keep)
        cmd = [sys.executable, "-m", "navbench", "sweep", os.fspath(config_path), "--out", out,
               "--workers", str(n_workers), "--no-progress"] + (["--quick"] if quick else [])
        cmd += ["--overwrite"] if keep is not None and os.path.exists(out) else []
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        with _PeakMemory(proc.pid) as memory:
            _, err = proc.communicate()
        wall = time.perf_counter() - t0
        if proc.returncode not in (0, 1):  # 1: some runs failed (counted below)
            raise RuntimeError(f"navbench sweep exited {proc.returncode}: {err.strip()[-500:]}")
        with open(os.path.join(out, "manifest.json")) as f:
            counts = json.load(f)["counts"]
    return {
        "config": os.fspath(config_path),
        "physics": getattr(config, "physics", "pymunk"),
        "quick": quick,
        "runs": counts["runs"],
        "failed": counts["failed"],
        "workers": n_workers,
        "wall_s": wall,
        "robot_seconds": cost.robot_seconds,
        "real_time_factor": cost.robot_seconds / wall,
        "robot_s_per_s_per_worker": cost.robot_seconds / wall / n_workers,
        "robot_steps_per_s_per_worker": cost.robot_seconds / CONTROL_STEP / wall / n_workers,
        "peak_mb_per_worker": memory.children_mb if n_workers > 1 else memory.root_mb,
        "peak_mb_main_process": memory.root_mb,
        "folder": None if keep is None else os.fspath(keep),
    }


#: the headline metrics whose medians a change of backend must not move beyond their 95 % intervals
HEADLINE_METRICS = ("coverage", "success_rate", "collisions")  #: success as a rate, with its Wilson interval


def headline_moves(baseline, other):
    """Compare two sweep folders of one config (``summary.csv``): for each (condition, algorithm) and
    each :data:`HEADLINE_METRICS` row without a threshold, whether ``other``'s median lies within
    ``baseline``'s 95 % interval. Returns {"rows", "within", "worst": [(condition, algorithm, metric,
    baseline median, its interval, other median)]} (the 5 largest moves relative to the interval)."""
    import pandas as pd

    def table(folder):
        t = pd.read_csv(os.path.join(folder, "summary.csv"))
        t = t[t["metric"].isin(HEADLINE_METRICS) & t["threshold"].isna()]
        return t.set_index(["condition", "algorithm", "metric"])

    base, new = table(baseline), table(other)
    both = base.join(new[["median"]].rename(columns={"median": "median_other"}), how="inner")
    both = both.dropna(subset=["median", "median_other"])
    half = ((both["ci_high"] - both["ci_low"]) / 2).where(lambda h: h > 0, 1e-12)
    inside = (both["median_other"] >= both["ci_low"] - 1e-12) & (both["median_other"] <= both["ci_high"] + 1e-12)
    worst = (both["median_other"] - both["median"]).abs().div(half).sort_values(ascending=False).index[:5]
    return {"rows": int(len(both)), "within": int(inside.sum()),
            "worst": [(*key, float(both.at[key, "median"]), (float(both.at[key, "ci_low"]), float(both.at[key, "ci_high"])),
                       float(both.at[key, "median_other"])) for key in worst]}


class _PeakMemory:
    """Peak resident memory (MB) of process ``pid`` and of each of its child processes while the
    block runs, from their high-water marks (VmHWM), polled every 0.25 s (Linux; 0 elsewhere)."""

    def __init__(self, pid):
        self.pid = int(pid)
        self.root_mb = self.children_mb = 0.0

    def __enter__(self):
        import threading

        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        return False

    def _poll(self):
        while True:
            self._sample()
            if self._stop.wait(0.25):
                return

    def _sample(self):
        root = str(self.pid)
        self.root_mb = max(self.root_mb, _high_water_mb(root))
        for pid in (p for p in os.listdir("/proc") if p.isdigit()) if os.path.isdir("/proc") else ():
            try:
                with open(f"/proc/{pid}/stat") as f:
                    if f.read().rsplit(")", 1)[1].split()[1] != root:
                        continue
            except (OSError, IndexError):
                continue
            self.children_mb = max(self.children_mb, _high_water_mb(pid))


def _high_water_mb(pid):
    """VmHWM of process ``pid`` in MB (0 if it is gone or there is no /proc)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            return int(next((line.split()[1] for line in f if line.startswith("VmHWM:")), "0")) / 1024
    except (OSError, ValueError):
        return 0.0


# ---------------------------------------------------------------- all


#: (kernel row, scenario it is cut from, batch); rows paired with a whole-step scenario are timed in
#: alternation with it, so that the machine's drift hits both alike
KERNEL_ROWS = (("lidar@1", "lidar_1", 1), ("lidar@64", "lidar_64", 64), ("vacuum@1", "vacuum_64", 1),
               ("vacuum@64", "vacuum_64", 64))
PAIRED = {"lidar_1": "lidar@1", "lidar_64": "lidar@64", "vacuum_64": "vacuum@64"}


def _medians(samples):
    return {k: statistics.median(v) for k, v in samples.items()}


CONTROLLER_BASELINE = "braitenberg_lidar"
CONTROLLER_ROOMS = 64  #: worlds of the controllers' benchmark: random 5 m rooms at clutter 0.1


@functools.lru_cache(maxsize=CONTROLLER_ROOMS)
def _goal_room(seed):
    from navbench.world.generate import random_world

    return random_world(seed, size=(5.0, 5.0), clutter=0.1)


def goal_controllers():
    """The registered controllers whose task is reaching a goal, by name."""
    from navbench.algorithms import available

    return [name for name, cls in available().items() if cls.task == "goal"]


def _alternating_medians(episodes, repeats):
    """{name: median s per control step} of each batch of ``episodes`` ({name: [Episode]}), timed in
    ``repeats`` rounds that each time every batch once, in turn (so that load drift hits all alike)."""
    times = {name: [] for name in episodes}
    for _ in range(repeats):
        for name, batch in episodes.items():
            times[name].append(time_episodes(batch, repeats=1))
    return {name: statistics.median(t) for name, t in times.items()}


def controller_result(steps, repeats=3, log=print):
    """Each goal controller's 64-world episode step against ``braitenberg_lidar``'s, in alternating rounds.

    The 64 worlds are random 5 m rooms at clutter 0.1 (world seeds 0-63) run as a coverage task, so
    that no robot stops at its goal; each timing spans at least 1 s of simulated steps (32 decisions
    of a 10 Hz planner at the least). Returns {name: {"step_ms", "over_baseline"}}.
    """
    from navbench.episode import Episode

    n_steps = max(steps, int(math.ceil(1.0 / CONTROL_STEP)))
    names = [CONTROLLER_BASELINE, *goal_controllers()]
    episodes = {name: [Episode(name, _goal_room(s), seed=s, duration=n_steps * CONTROL_STEP, task="coverage")
                       for s in range(CONTROLLER_ROOMS)] for name in names}
    steps_s = _alternating_medians(episodes, repeats)
    out = {name: {"step_ms": t * 1e3, "over_baseline": t / steps_s[CONTROLLER_BASELINE]} for name, t in steps_s.items()}
    log("controllers (64 worlds, ms/step, x braitenberg_lidar): "
        + ", ".join(f"{n} {r['step_ms']:.2f} ({r['over_baseline']:.2f}x)" for n, r in out.items()))
    return out


def new_coverage_controllers():
    """The registered coverage controllers that the vacuum scenario's study mix lacks, by name."""
    from navbench.algorithms import available

    return [name for name, cls in available().items() if cls.task == "coverage" and name not in VACUUM_METHODS]


def coverage_controller_result(steps, repeats=3, log=print, names=None, scenario="vacuum_64"):
    """Each coverage controller beyond the study mix alone in scenario 3's 64 worlds against scenario 3's own
    mix (:data:`VACUUM_METHODS`), in alternating rounds (issue 17: within 1.5x per robot-step).

    The worlds, seeds, duration and backend are scenario 3's (``vacuum_64``: the empty room and random
    5 m rooms of clutter 0.1 and 0.2); only the controller differs. The runs are at least 1 s of simulated
    steps (32 decisions of a 10 Hz planner). ``names``: the controllers (default
    :func:`new_coverage_controllers`; ``bcd`` plans each of the 43 rooms once, about 3 s each, before
    its first timing); ``scenario``: the worlds (``vacuum_<B>``). Returns {name: {"step_ms", "over_vacuum_64"}},
    the baseline under the key ``scenario``.
    """
    n_steps = max(steps, int(math.ceil(1.0 / CONTROL_STEP)))
    mix = scenario_episodes(scenario, n_steps)
    names = [scenario, *(new_coverage_controllers() if names is None else names)]
    episodes = {name: mix if name == scenario else [dataclasses.replace(e, algorithm=name) for e in mix]
                for name in names}
    steps_s = _alternating_medians(episodes, repeats)
    out = {name: {"step_ms": t * 1e3, "over_vacuum_64": t / steps_s[scenario]} for name, t in steps_s.items()}
    log(f"coverage controllers ({len(mix)} worlds of scenario 3, ms/step, x its study mix): "
        + ", ".join(f"{n} {r['step_ms']:.2f} ({r['over_vacuum_64']:.2f}x)" for n, r in out.items()))
    return out


COST_BATCHES = (1, 4, 32)  #: worlds of the batches :func:`controller_costs` times
COST_WORLDS = 2  #: distinct worlds (random 5 m rooms at clutter 0.1, world seeds 0, 1) its batches cycle through
COST_STEPS = 150  #: control steps per timed run of :func:`controller_costs` (4.8 simulated s)


def controller_costs(names=None, steps=COST_STEPS, repeats=3, log=print):
    """What each controller costs a sweep, on the sweeps' default physics (hybrid) at the 32 ms step, in
    CPU time (so that a loaded machine does not inflate it much): {name: (one_s, lone_s, per_robot_s,
    reset_s)}, the rows of :data:`navbench.sweep.CONTROLLER_COSTS`.

    Each is the episode loop's step (engine, its sensors, coverage grid, metrics and the controller: the
    CPU time of a ``steps``-step run less that of a run a fifth as long, so that the set-up cancels), in s
    per control step, at each of :data:`COST_BATCHES` worlds (median of ``repeats`` rounds after a
    warm-up): ``one_s`` that of a one-robot batch, ``lone_s + B * per_robot_s`` the line through 4 and 32
    robots (a batch of one costs far less than that line's intercept: wall_follow 0.9 ms a step against
    2.2 ms at 4 robots and 3.1 at 32). ``reset_s`` (s) is the median of the controller's ``reset`` for one
    robot in each of :data:`COST_WORLDS` worlds it has not seen (a planner plans there), timed first so
    that the step runs reuse any cached plan. The runs are coverage tasks so that no robot stops at its goal.
    """
    from navbench.algorithms import available
    from navbench.episode import Episode, run_episodes

    names = list(names or [n for n, cls in available().items() if not cls.__module__.startswith(__name__)])
    short = max(1, steps // 5)
    out = {}
    for name in names:
        reset = statistics.median(_reset_seconds(name, _goal_room(s)) for s in range(COST_WORLDS))
        runs = {(b, n): [Episode(name, _goal_room(s % COST_WORLDS), seed=s, duration=n * CONTROL_STEP,
                                 task="coverage", physics="hybrid") for s in range(b)]
                for b in COST_BATCHES for n in (steps, short)}
        cpu = {key: [] for key in runs}
        for r in range(repeats + 1):  # the first round warms up (caches, first-touch memory)
            for key, episodes in runs.items():
                t0 = time.process_time()
                run_episodes(episodes, memory=None)
                if r:
                    cpu[key].append(time.process_time() - t0)
        one, few, many = ((statistics.median(cpu[b, steps]) - statistics.median(cpu[b, short])) / (steps - short)
                          for b in COST_BATCHES)
        (_, b_few, b_many) = COST_BATCHES
        per_robot = max(0.0, (many - few) / (b_many - b_few))
        out[name] = (max(0.0, one), max(0.0, few - b_few * per_robot), per_robot, reset)
        log(f"{name}: one robot {one * 1e6:.0f} us, {b_few} robots {few * 1e6:.0f} us, {b_many} robots "
            f"{many * 1e6:.0f} us a step; reset {reset:.3g} s per world (CPU time)")
    return out


def _reset_seconds(name, world):
    """CPU seconds of controller ``name``'s reset for one robot in ``world`` (its first observation built first)."""
    from navbench.algorithms import registry
    from navbench.episode import _extend, _reset_observation, _sensor_config
    from navbench.world.noise import Streams
    from navbench.world.sim import Simulation

    controller = registry.get(name)({})
    config = _sensor_config(controller, True)
    with Simulation([world], seeds=[0], sensors=config, physics="hybrid") as sim:
        goal = world.goal if world.goal is not None else (np.nan, np.nan)
        obs = _extend(sim.observe(), sim, np.array([world.start], dtype=float), np.array([goal], dtype=float))
        obs = _reset_observation(controller, obs, slice(0, 1), [world])
        rng = Streams([(world.hash, world.params.get("seed"), 0)])
        t0 = time.process_time()
        controller.reset(obs, rng)
        return time.process_time() - t0


def format_costs(costs):
    """:func:`controller_costs` as the Python literal of :data:`navbench.sweep.CONTROLLER_COSTS`."""
    return "\n".join(f'    "{name}": ({", ".join(f"{v:.3g}" for v in row)}),' for name, row in costs.items())


def run_all(steps=300, repeats=3, sweep_config="configs/vacuum.yaml", quick_sweep=True, sweep=True, log=print,
            backends=True, gym=True, maps=True, controllers=True, keep=None):
    """Every benchmark; returns a JSON-able dict with the ratios.

    Each scenario and its kernels are measured in ``repeats`` alternating rounds
    (one timed run of each per round) and the medians kept. ``keep``: a folder that keeps the two
    sweeps' outputs (``keep/pymunk``, ``keep/hybrid``), whose headline medians are then compared.
    """
    out = {"machine": machine(), "scenarios": {}, "kernels": {}, "ratios": {}}
    rows = {label: (scenario, batch) for label, scenario, batch in KERNEL_ROWS}
    for name, n in (("lidar_1", 5 * steps), ("lidar_64", steps), ("vacuum_64", steps)):
        label = PAIRED[name]
        runs, kernels = [], {}
        for _ in range(repeats):
            runs.append(scenario_result(name, n, repeats=1))
            for k, t in kernel_times(*rows[label], n, repeats=1).items():
                kernels.setdefault(k, []).append(t)
        step = statistics.median(r["step_ms"] for r in runs) / 1e3
        batch = runs[0]["batch"]
        out["scenarios"][name] = res = {"batch": batch, "step_ms": step * 1e3, "steps_per_s": 1.0 / step,
                                        "robot_steps_per_s": batch / step}
        out["kernels"][label] = _medians(kernels)
        log(f"{name}: {res['step_ms']:.3f} ms/step, {res['robot_steps_per_s']:,.0f} robot-steps/s; kernels "
            + ", ".join(f"{k} {v * 1e6:.0f} us" for k, v in out["kernels"][label].items()))
    out["kernels"]["vacuum@1"] = kernel_times(*rows["vacuum@1"], 5 * steps, repeats=repeats)
    _limits(out, log)
    if backends:
        _compare_backends(out, steps, repeats, log)
    ratios = out["ratios"]
    if gym:
        _gym(out, steps, repeats, log)
    if controllers:
        out["controllers"] = res = controller_result(steps, repeats, log=log)
        for name, r in res.items():
            if name != CONTROLLER_BASELINE:
                ratios[f"{name}_64_over_{CONTROLLER_BASELINE}"] = r["over_baseline"]
        out["coverage_controllers"] = res = coverage_controller_result(steps, repeats, log=log)
        for name, r in res.items():
            if name != "vacuum_64":
                ratios[f"{name}_64_over_vacuum_64"] = r["over_vacuum_64"]
    if maps:  # scenario 8: the pinned building map (navbench.bench_maps)
        from navbench.bench_maps import map_result

        out["map"] = res = map_result(steps, repeats, log=log)
        out["ratios"]["map_step_over_bench_room"] = res["step_over_bench_room"]
    for name, kernels in PAIRED.items():
        total = sum(out["kernels"][kernels].values())
        ratios[f"{name}_step_over_kernel_sum"] = out["scenarios"][name]["step_ms"] / 1e3 / total
    for (label, kernel), note in PERFORMANCE_NOTES.items():
        t = out["kernels"].get(label, {}).get(kernel)
        if t is not None:
            ratios[f"{kernel} ({label})_over_performance_notes"] = t / note
    out["yardstick_s"] = yardstick_times(building=BUILDING_MAP if maps else None)
    for name, t in out["yardstick_s"].items():
        ratios[f"shortest_path_{name}_over_budget"] = t / YARDSTICK_BUDGETS[name]
    log("shortest path: " + ", ".join(f"{k} {v:.2f} s" for k, v in out["yardstick_s"].items()))
    if sweep:
        t0 = time.perf_counter()
        kept = {b: None if keep is None else os.path.join(os.fspath(keep), b) for b in ("pymunk", "hybrid")}
        out["sweep"] = res = sweep_result(sweep_config, quick=quick_sweep, physics="pymunk", keep=kept["pymunk"])
        res["vacuum_64_same_minute"] = scenario_result("vacuum_64", steps, repeats)
        ratios["sweep_per_worker_over_vacuum_64"] = (res["robot_steps_per_s_per_worker"]
                                                     / res["vacuum_64_same_minute"]["robot_steps_per_s"])
        log(f"sweep: {res['runs']} runs in {res['wall_s']:.1f} s ({time.perf_counter() - t0:.0f} s with the "
            f"re-measured vacuum_64), {res['robot_s_per_s_per_worker']:,.0f} robot-s/s per worker, "
            f"peak {res['peak_mb_per_worker']:.0f} MB per worker")
        # scenario 7: the same sweep on the hybrid backend, right after
        out["sweep_hybrid"] = hyb = sweep_result(sweep_config, quick=quick_sweep, physics="hybrid", keep=kept["hybrid"])
        ratios["sweep_hybrid_speedup"] = res["wall_s"] / hyb["wall_s"]
        ratios["sweep_real_time_per_core"] = res["real_time_factor"] / res["workers"]
        ratios["sweep_hybrid_real_time_per_core"] = hyb["real_time_factor"] / hyb["workers"]
        log(f"sweep on hybrid physics (the default): {hyb['wall_s']:.1f} s, "
            f"{ratios['sweep_hybrid_real_time_per_core']:,.0f}x real time per core (issue 20's goal: >= 3,500x), "
            f"{ratios['sweep_hybrid_speedup']:.2f}x the pymunk sweep's speed (goal: >= 2.5x; pymunk: "
            f"{ratios['sweep_real_time_per_core']:,.0f}x real time per core), "
            f"peak {hyb['peak_mb_per_worker']:.0f} MB per worker")
        if keep is not None:
            out["headline_moves"] = moves = headline_moves(kept["pymunk"], kept["hybrid"])
            ratios["headline_medians_within_pymunk_intervals"] = moves["within"] / max(moves["rows"], 1)
            log(f"headline medians on hybrid within pymunk's 95 % intervals: {moves['within']} of {moves['rows']}")
    return out


def _limits(out, log):
    """Issue 15's figures (navbench.bench_limits): the per-step checks against scenario 1's step, and the
    empty 100 m room's 5 s episode against its CPU and memory budget."""
    from navbench.bench_limits import checks_result, room_100m_result

    out["checks"] = checks_result(out["scenarios"]["lidar_1"]["step_ms"] / 1e3, log=log)
    out["room_100m"] = room = room_100m_result(log=log)
    out["ratios"]["per_step_checks_over_budget"] = out["checks"]["over_budget"]
    out["ratios"]["room_100m_cpu_over_budget"] = room["cpu_over_budget"]
    out["ratios"]["room_100m_memory_over_budget"] = room["memory_over_budget"]


def _gym(out, steps, repeats, log):
    """The gymnasium environments (navbench.gym.speed): Goal-v0 (180-beam lidar), Avoid-v0 and Coverage-v0
    (IR) at 1, 64 and 1,024 worlds, against SyncVectorEnv and the engine; skipped without gymnasium."""
    try:
        from navbench.gym.speed import gym_result
    except ImportError:
        log("gym: skipped (gymnasium is not installed: pip install 'navbench[gym]')")
        return
    out["gym"] = {}
    for task in ("goal", "avoid", "coverage"):
        res = gym_result(steps=max(1, steps // 10), repeats=repeats, task=task, log=log)
        out["gym"][task] = {str(n): {k: n / t for k, t in row.items()} for n, row in res["rows"].items()}
        out["ratios"].update(res["ratios"])


#: (batch, share of the 64-world steps) of the backend comparison (scenario 6)
BACKEND_ROWS = ((64, 1.0), (256, 1 / 2), (1024, 1 / 3))


def _compare_backends(out, steps, repeats, log):
    """Scenario 6: the vacuum set-up on each physics backend, timed in alternation."""
    for batch, share in BACKEND_ROWS:
        n_steps = max(20, int(steps * share))
        step_ms = {"pymunk": [], "kinematic": [], "hybrid": []}
        for _ in range(repeats):
            for physics, times in step_ms.items():
                name = f"vacuum_{batch}" + ("" if physics == "pymunk" else f"_{physics}")
                times.append(scenario_result(name, n_steps, repeats=1)["step_ms"])
        for physics, times in step_ms.items():
            step = statistics.median(times) / 1e3
            out["scenarios"][f"vacuum_{batch}_{physics}"] = {"batch": batch, "step_ms": step * 1e3,
                                                             "steps_per_s": 1.0 / step, "robot_steps_per_s": batch / step}
        for physics in ("kinematic", "hybrid"):
            speedup = statistics.median(step_ms["pymunk"]) / statistics.median(step_ms[physics])
            out["ratios"][f"vacuum_{batch}_{physics}_speedup"] = speedup
            log(f"vacuum_{batch}: {physics} backend {speedup:.2f}x the pymunk backend")


def machine():
    """The machine the figures were measured on."""
    import platform

    import pymunk
    import shapely

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__, "pymunk": pymunk.version,
            "shapely": shapely.__version__, "time": time.strftime("%Y-%m-%d %H:%M")}


YARDSTICK_BUDGETS = {"room_5m_clutter_0.3": 1.0, "building_40m": 10.0}  #: s, issue 16's budgets


BUILDING_MAP = "benchmarks/maps/building.yaml"  #: the pinned 40 m building (scenario 8)


def yardstick_times(repeats=3, building=BUILDING_MAP):
    """Seconds to compute ``shortest_path_m`` from scratch (median over ``repeats`` worlds): 5 m rooms at
    clutter 0.3 (world seeds 2000...), and the pinned 40 m building map if it (and its image) is there
    and ``building`` is not None (it is timed with the map scenario: ``--no-maps`` skips both)."""
    from navbench.metrics.navigation import shortest_path_length
    from navbench.world import WorldError, paths, random_world
    from navbench.world.occupancy import read_map

    cases = {"room_5m_clutter_0.3": [random_world(2000 + k, clutter=0.3) for k in range(repeats)]}
    try:
        if building is not None:
            cases["building_40m"] = [read_map(building, seed=2000)]
    except WorldError:  # not part of this checkout
        pass
    out = {}
    for name, worlds in cases.items():
        times = []
        for world in worlds:
            paths.clear_cache()
            t0 = time.perf_counter()
            shortest_path_length(world, world.start[:2], world.goal, 0.05)
            times.append(time.perf_counter() - t0)
        out[name] = statistics.median(times)
    return out


def estimate_accuracy(configs, log=print):
    """Each config's `navbench check --quick` estimate (set-up included) against the measured wall time of
    its `navbench sweep --quick` (into a temporary folder): one dict per config; suites are skipped (their
    parts are configs of their own), and so are configs that do not check.

    Each row also has the sweep's CPU time over the cores (``cpu_per_core_s``: its own and its workers',
    user and system), which a loaded machine does not inflate as it does the wall time, and the load
    average (1 min) at its end.
    """
    import resource
    import tempfile
    from pathlib import Path

    from navbench.sweep import SweepError, check, run_sweep
    from navbench.sweep.config import ConfigError, SuiteConfig
    from navbench.sweep.executors import default_workers

    def cpu():
        return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                     resource.getrusage(resource.RUSAGE_CHILDREN)))

    rows = []
    for path in configs:
        try:
            config, _, cost, _ = check(path, quick=True)
        except (ConfigError, SweepError, ValueError) as exc:
            log(f"{path}: skipped ({exc})")
            continue
        if isinstance(config, SuiteConfig):
            continue
        with tempfile.TemporaryDirectory() as tmp:
            started, cpu_started = time.perf_counter(), cpu()
            run_sweep(path, out=Path(tmp) / "out", quick=True, progress=False, log=lambda *a: None)
            wall, cpu_s = time.perf_counter() - started, cpu() - cpu_started
        ratio = wall / cost.wall_seconds if cost.wall_seconds > 0 else float("inf")
        rows.append({"config": str(path), "runs": cost.runs, "estimate_s": cost.wall_seconds,
                     "setup_s": cost.setup_seconds, "measured_s": wall, "measured_over_estimate": ratio,
                     "cpu_per_core_s": cpu_s / default_workers(), "load": os.getloadavg()[0],
                     "within_3x": bool(1 / 3 <= ratio <= 3 or max(wall, cost.wall_seconds) < 1.0)})
        log(f"{path}: estimated {cost.wall_seconds:.1f} s, measured {wall:.1f} s ({ratio:.2f}x), "
            f"{cpu_s / default_workers():.1f} CPU-s per core, load {rows[-1]['load']:.1f}")
    return rows


def format_estimates(rows):
    """The rows of :func:`estimate_accuracy` as a table (a sweep of under 1 s either way counts as within 3x)."""
    lines = [f"{'config':<28} {'runs':>5} {'estimate s':>11} {'set-up s':>9} {'measured s':>11} {'ratio':>7}  "
             f"within 3x {'CPU-s/core':>11} {'load':>5}"]
    lines += [f"{r['config']:<28} {r['runs']:>5} {r['estimate_s']:>11.1f} {r['setup_s']:>9.1f} {r['measured_s']:>11.1f} "
              f"{r['measured_over_estimate']:>7.2f}  {'yes' if r['within_3x'] else 'NO':<9} {r['cpu_per_core_s']:>11.1f} "
              f"{r['load']:>5.1f}" for r in rows]
    return "\n".join(lines)


def format_table(out):
    """The benchmark results as text: ratios first, then the figures they come from."""
    m = out["machine"]
    lines = [f"navbench bench on {m['cpu']} ({m['cores']} cores), Python {m['python']}, numpy {m['numpy']}, "
             f"pymunk {m['pymunk']}, {m['time']}", "", "ratios (measured in this run):"]
    lines += [f"  {name:<45} {value:8.2f}" for name, value in out["ratios"].items()]
    lines += ["", "scenarios:"]
    for name, r in out["scenarios"].items():
        lines.append(f"  {name:<20} batch {r['batch']:>4}  {r['step_ms']:8.3f} ms/step  {r['steps_per_s']:>9,.0f} steps/s  "
                     f"{r['robot_steps_per_s']:>9,.0f} robot-steps/s")
    lines += ["", "kernels alone (us per call):"]
    names = sorted({k for t in out["kernels"].values() for k in t})
    lines.append("  " + " " * 10 + "".join(f"{k:>11}" for k in names) + f"{'sum':>11}")
    for label, t in out["kernels"].items():
        lines.append(f"  {label:<10}" + "".join(f"{t[k] * 1e6:>11.0f}" if k in t else f"{'-':>11}" for k in names)
                     + f"{sum(t.values()) * 1e6:>11.0f}")
    for task, rows in out.get("gym", {}).items():
        lines += ["", f"gym {task} (robot-steps/s):"]
        for n, row in rows.items():
            lines.append(f"  {n:>5} worlds  " + "  ".join(f"{k} {v:>9,.0f}" for k, v in row.items()))
    if "controllers" in out:
        lines += ["", "controllers, 64 worlds (ms/step, x braitenberg_lidar):"]
        lines += [f"  {n:<20} {r['step_ms']:8.3f}  {r['over_baseline']:6.2f}x" for n, r in out["controllers"].items()]
    if "checks" in out:
        c, r = out["checks"], out["room_100m"]
        lines += ["", f"per-step checks {c['checks_us']:.1f} us = {100 * c['share']:.2f} % of lidar_1's step (budget 2 %); "
                  f"100 m room 5 s episode {r['cpu_s']:.1f} CPU s (budget 5), peak {r['peak_mb']:.0f} MB (budget 1,024)"]
    if "map" in out:
        r = out["map"]
        lines += ["", f"map {r['map']} ({r['edges']:,} edges, simplify {r['simplify']:g}): load {r['load_s']:.1f} s "
                  f"(budget 10), first episode set-up {r['first_setup_s']:.1f} s, further (map, seed) episode set-up {r['setup_s']:.2f} s "
                  f"(budget 2; engine {r['engine_setup_s']:.2f} s), a goal episode's with its shortest path "
                  f"{r['goal_first_setup_s']:.1f} s first, {r['goal_setup_s']:.2f} s further; "
                  f"lone lidar+IR step {r['step_ms']:.3f} ms "
                  f"({r['step_over_bench_room']:.2f}x bench_room's {r['bench_room_step_ms']:.3f} ms)"]
    if "headline_moves" in out:
        m = out["headline_moves"]
        lines += ["", f"headline medians (coverage, success, collisions) on hybrid within pymunk's 95 % intervals: "
                  f"{m['within']} of {m['rows']}; the largest moves:"]
        lines += [f"  {c} / {a} / {k}: pymunk {b:.4g} [{lo:.4g}, {hi:.4g}], hybrid {o:.4g}"
                  for c, a, k, b, (lo, hi), o in m["worst"]]
    for key in ("sweep", "sweep_hybrid"):
        if key in out:
            s = out[key]
            lines += ["" if key == "sweep" else None,
                      f"sweep {s['config']}{' --quick' if s['quick'] else ''} on {s['physics']}: {s['runs']} runs, "
                      f"{s['workers']} workers, {s['wall_s']:.1f} s wall, real-time factor {s['real_time_factor']:,.0f} "
                      f"({s['real_time_factor'] / s['workers']:,.0f} per core), {s['robot_s_per_s_per_worker']:,.0f} "
                      f"robot-s/s per worker, peak {s['peak_mb_per_worker']:.0f} MB per worker"]
    if "sweep_hybrid" in out:
        lines.append(f"hybrid sweep / pymunk sweep: {out['ratios']['sweep_hybrid_speedup']:.2f}x the speed (goal >= 2.5x); "
                     f"{out['ratios']['sweep_hybrid_real_time_per_core']:,.0f}x real time per core (goal >= 3,500x)")
    return "\n".join(line for line in lines if line is not None)
