"""What the gymnasium environments share: options, worlds per reset, and a batch of B episodes.

The single :class:`navbench.gym.env.NavEnv` is a batch of one; the native
:class:`navbench.gym.env.NavVectorEnv` is a batch of B in one
:class:`navbench.world.sim.Simulation`. Rewards, terminations and metrics are
computed here, batched, so both give the same numbers (see docs/gym.md).
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from navbench.metrics.coverage import COVERAGE_TASKS, CoverageGrid
from navbench.world import epuck
from navbench.world.sensors import SensorConfig
from navbench.world.sim import PHYSICS, Simulation

TASKS = ("goal", "coverage", "avoid")
SENSORS = ("lidar", "ir", "ground")
TOP_SPEED = epuck.WHEEL_RADIUS * epuck.MAX_WHEEL_SPEED  #: m/s, the e-puck's top forward speed

PROGRESS_REWARD = 10.0  #: goal: reward per metre of progress towards the goal
SUCCESS_REWARD = 10.0  #: goal: reward on arrival
CONTACT_PENALTY = 0.1  #: goal and avoid: penalty per control step in contact
COVERAGE_REWARD = 100.0  #: coverage: reward per m^2 newly covered (1 per dm^2)


class EnvConfigError(ValueError):
    """Bad environment arguments; the message names the argument."""


@dataclass(frozen=True)
class Options:
    """The keyword arguments of every navbench environment (validated; see docs/gym.md).

    sensors : which of lidar, ir, ground to observe (default per task)
    lidar_beams : lidar beams over 360 degrees
    noise : sensor and odometry noise at the Webots levels
    physics : pymunk or kinematic
    duration : s of simulated time before an episode is truncated
    size, clutter : the random world of each reset (room inside, m; obstacle share)
    scenario : a named scenario instead (the same world every reset)
    world_file : a GeoJSON world file or a ROS map_server YAML map instead
    world_pool : N random worlds (world seeds pool_seed .. pool_seed + N - 1) generated once;
        a reset with seed s draws world s mod N
    localisation : "true" (goal from the true pose) or "odometry" (from dead reckoning)
    flatten : one Box observation instead of a Dict
    terminate_on_contact : an episode ends (terminated) at its first contact
    goal_tolerance : m, the goal counts as reached within this distance
    """

    task: str = "goal"
    sensors: tuple | None = None
    lidar_beams: int = 180
    noise: bool = True
    physics: str = "pymunk"
    duration: float | None = None
    size: tuple = (2.0, 2.0)
    clutter: float = 0.1
    scenario: str | None = None
    world_file: str | None = None
    world_pool: int | None = None
    pool_seed: int = 0
    localisation: str = "true"
    flatten: bool = False
    terminate_on_contact: bool = False
    goal_tolerance: float = 0.05
    render_mode: str | None = None

    @classmethod
    def from_kwargs(cls, task, kwargs):
        names = [f.name for f in fields(cls) if f.name != "task"]
        for key in kwargs:
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f" (one of {', '.join(names)})"
                raise EnvConfigError(f"unknown navbench environment argument {key!r}{hint}")
        opts = cls(task=task, **kwargs)
        opts._validate()
        return opts

    def _validate(self):
        def bad(name, why):
            raise EnvConfigError(f"navbench environment argument {name}={getattr(self, name)!r}: {why}")

        if self.task not in TASKS:
            bad("task", f"one of {', '.join(TASKS)}")
        if self.sensors is not None:
            if isinstance(self.sensors, str) or not all(s in SENSORS for s in self.sensors) or not self.sensors:
                bad("sensors", f"a non-empty list of {', '.join(SENSORS)}")
        if not (isinstance(self.lidar_beams, int) and 1 <= self.lidar_beams <= 10_000):
            bad("lidar_beams", "an integer in [1, 10000]")
        if self.physics not in PHYSICS:
            bad("physics", f"one of {', '.join(PHYSICS)}")
        if self.duration is not None and not (isinstance(self.duration, (int, float)) and
                                              epuck.CONTROL_STEP <= self.duration <= 7 * 24 * 3600):
            bad("duration", "seconds, at least one control step (0.032) and at most a week")
        if self.world_file is not None and not isinstance(self.world_file, (str, Path)):
            bad("world_file", "a path to a GeoJSON world or a ROS map_server YAML map")
        if sum(x is not None for x in (self.scenario, self.world_file, self.world_pool)) > 1:
            raise EnvConfigError("navbench environment arguments scenario, world_file and world_pool exclude "
                                 "each other")
        if self.world_pool is not None and not (isinstance(self.world_pool, int) and self.world_pool >= 1):
            bad("world_pool", "a positive integer (the number of worlds)")
        if self.localisation not in ("true", "odometry"):
            bad("localisation", "'true' or 'odometry'")
        if self.render_mode not in (None, "rgb_array"):
            bad("render_mode", "None or 'rgb_array'")
        if not (isinstance(self.goal_tolerance, (int, float)) and 0 < self.goal_tolerance < 10):
            bad("goal_tolerance", "metres, in (0, 10)")

    @property
    def observed(self):
        """The observed sensors, in observation order."""
        default = {"goal": ("lidar",), "coverage": ("ir",), "avoid": ("ir",)}[self.task]
        return tuple(s for s in SENSORS if s in (self.sensors or default))

    @property
    def episode_steps(self):
        """Control steps before truncation."""
        duration = self.duration if self.duration is not None else {"goal": 60.0, "coverage": 300.0,
                                                                    "avoid": 120.0}[self.task]
        return max(1, int(round(duration / epuck.CONTROL_STEP)))

    def sensor_config(self):
        on = self.observed
        return SensorConfig(ir="ir" in on, ground="ground" in on, lidar="lidar" in on,
                            lidar_beams=self.lidar_beams, noise=self.noise)


def autoreset_seed(seed, index, k):
    """The episode seed of the ``k``-th autoreset (k = 1, 2, ...) of sub-env ``index`` after
    ``reset(seed=seed)``: the first 8 bytes of BLAKE2b("navbench-autoreset/seed/index/k"),
    little-endian, modulo 2**31 (a seed :func:`navbench.world.random_world` accepts)."""
    text = f"navbench-autoreset/{int(seed)}/{int(index)}/{int(k)}".encode()
    return int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "little") % 2**31


@functools.lru_cache(maxsize=256)
def _random_world(seed, size, clutter):
    """:func:`navbench.world.random_world`, remembered: envs of one process share their pools'
    worlds (a world takes 0.05-0.2 s to generate; it depends on its arguments alone)."""
    from navbench.world import random_world

    return random_world(seed, size=size, clutter=clutter)


class Worlds:
    """The world of each reset seed, by the options' rule (see :class:`Options`)."""

    def __init__(self, opts):
        self.opts = opts
        self.pool = self.fixed = None
        if opts.scenario is not None:
            from navbench.world.scenarios import scenario

            try:
                self.fixed = scenario(opts.scenario)
            except (KeyError, ValueError) as exc:
                raise EnvConfigError(f"navbench environment argument scenario={opts.scenario!r}: {exc}") from None
        elif opts.world_file is not None:
            self.fixed = _load_world_file(opts.world_file)
        elif opts.world_pool is not None:
            self.pool = [self._random(opts.pool_seed + j) for j in range(opts.world_pool)]
        else:
            self._random(0)  # bad size or clutter: an error now, not at the first reset
        if opts.task == "goal" and self.fixed is not None and self.fixed.goal is None:
            raise EnvConfigError(f"task goal needs a world with a goal ({self.fixed.name} has none)")

    def _random(self, world_seed):
        from navbench.world import WorldError

        try:
            return _random_world(int(world_seed), tuple(self.opts.size), self.opts.clutter)
        except (WorldError, TypeError, ValueError) as exc:
            raise EnvConfigError(f"navbench environment arguments size/clutter: {exc}") from None

    def __call__(self, seed):
        """The world of a reset with episode seed ``seed``."""
        if self.fixed is not None:
            return self.fixed
        if self.pool is not None:
            return self.pool[seed % len(self.pool)]
        return self._random(seed)


def _load_world_file(path):
    """A world from a GeoJSON file or a ROS map_server YAML map (see docs/maps.md)."""
    from navbench.world import World, WorldError
    from navbench.world.occupancy import read_map

    path = Path(path)
    if not path.is_file():
        raise EnvConfigError(f"navbench environment argument world_file: no such file {path}")
    try:
        if path.suffix.lower() in (".geojson", ".json"):
            return World.from_geojson(path)
        return read_map(path)
    except WorldError as exc:
        raise EnvConfigError(f"navbench environment argument world_file: {exc}") from None


class Batch:
    """B episodes in one :class:`Simulation`: rewards, terminations and metrics, batched.

    ``start(worlds, seeds)`` begins every episode afresh; ``restart(rows, worlds, seeds)``
    some of them (through :meth:`Simulation.reset_worlds`); ``step(wheels (B, 2) rad/s,
    stepping (B,) bool or None)`` returns (observation dict, reward (B,), terminated (B,),
    truncated (B,)). Observations are float32, (B, ...) per key.
    """

    def __init__(self, opts):
        self.opts = opts
        self.config = opts.sensor_config()
        self._task, self._observed, self._episode_steps = opts.task, opts.observed, opts.episode_steps
        self.episode_s = self._episode_steps * epuck.CONTROL_STEP  #: s, an episode's simulated length
        self._frame = "odometry" if opts.localisation == "odometry" else "pose"  # the goal's robot frame
        self.sim = None
        self.coverage = None

    def close(self):
        """Tear the simulation's physics down explicitly (see :meth:`Simulation.close`)."""
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def start(self, worlds, seeds):
        worlds = list(worlds)
        self.close()
        self.sim = Simulation(worlds, seeds=seeds, sensors=self.config, physics=self.opts.physics)
        n = len(worlds)
        self.worlds, self.seeds = worlds, list(seeds)
        self.steps = np.zeros(n, dtype=np.int64)
        self.goals = np.zeros((n, 2))
        self.distance = np.zeros(n)
        self.path = np.zeros(n)
        self.contact_time = np.zeros(n)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.in_contact = np.zeros(n, dtype=bool)
        self.time_to_goal = np.full(n, np.nan)
        self.coverage = CoverageGrid(worlds, duration=self.episode_s) if self.opts.task in COVERAGE_TASKS else None
        raw = self.sim.observe()
        self._begin(np.arange(n), raw)
        return self._observation(raw)

    def restart(self, rows, worlds, seeds):
        rows = np.asarray(rows, dtype=np.int64)
        worlds = list(worlds)
        raw = self.sim.reset_worlds(rows, worlds, seeds)
        for j, b in enumerate(rows.tolist()):
            self.worlds[b], self.seeds[b] = worlds[j], int(seeds[j])
        self.steps[rows] = 0
        self.path[rows] = self.contact_time[rows] = 0.0
        self.collisions[rows] = 0
        self.in_contact[rows] = False
        self.time_to_goal[rows] = np.nan
        if self.coverage is not None:
            self.coverage.replace(rows, worlds, duration=self.episode_s)
        self._begin(rows, raw)
        return self._observation(raw)

    def _begin(self, rows, raw):
        """Goal distances and first coverage of the episodes ``rows`` at their start poses."""
        for b in rows.tolist():
            goal = self.worlds[b].goal
            self.goals[b] = (np.nan, np.nan) if goal is None else goal
        pose = raw["pose"]
        self.distance[rows] = np.hypot(*(pose[rows, :2] - self.goals[rows]).T)
        if self.coverage is not None:
            active = np.zeros(len(pose), dtype=bool)
            active[rows] = True
            self.coverage.update(pose[:, :2], pose[:, :2], active)
        self.pose, self.raw = pose, raw

    def step(self, wheels, stepping=None):
        """One control step of the episodes ``stepping`` (None: all)."""
        old = self.pose
        raw = self.sim.step(wheels, stepping)
        if stepping is None and len(old) == 1 and self._task != "coverage":
            return self._step_one(old, raw)
        pose, contact = raw["pose"], raw["contact"]
        delta = pose - old  # (B, 3)
        self.path += np.hypot(delta[:, 0], delta[:, 1])
        if stepping is None:
            self.steps += 1
            touching = contact
        else:
            self.steps += stepping
            touching = contact & stepping
        contacts = np.count_nonzero(touching)  # mostly none: their accounting is skipped
        if contacts:
            self.contact_time += touching * self.sim.dt
            self.collisions += touching & ~self.in_contact
        self.in_contact = touching if stepping is None else np.where(stepping, contact, self.in_contact)
        goal_offset = None
        if self._task == "goal":
            reward, terminated, goal_offset = self._goal_step(pose)
        elif self._task == "coverage":
            before = self.coverage.count.copy()
            self.coverage.update(old[:, :2], pose[:, :2], stepping)
            reward = COVERAGE_REWARD * self.coverage.res**2 * (self.coverage.count - before)
            terminated = np.zeros(len(pose), dtype=bool)
        else:
            mid = old[:, 2] + 0.5 * delta[:, 2]
            reward = (delta[:, 0] * np.cos(mid) + delta[:, 1] * np.sin(mid)) / (self.sim.dt * TOP_SPEED)
            terminated = np.zeros(len(pose), dtype=bool)
        if contacts and self._task != "coverage":
            reward -= CONTACT_PENALTY * touching
        if contacts and self.opts.terminate_on_contact:
            terminated |= touching
        truncated = self.steps >= self._episode_steps
        if np.count_nonzero(terminated):
            truncated &= ~terminated
        self.pose, self.raw = pose, raw  # raw: the engine's last observation (what render draws)
        if stepping is not None:
            reward = np.where(stepping, reward, 0.0)
            terminated &= stepping
            truncated &= stepping
        return self._observation(raw, goal_offset), reward, terminated, truncated

    def _step_one(self, old, raw):
        """:meth:`step` of a lone goal or avoid episode on Python numbers: the same float operations
        in the same order (NumPy's hypot, cosine and sine; the vector env test is its twin)."""
        (x0, y0, a0), = old.tolist()
        (x, y, a), = raw["pose"].tolist()
        dx, dy, da = x - x0, y - y0, a - a0
        self.path[0] += float(np.hypot(dx, dy))
        self.steps[0] += 1
        steps, touching = int(self.steps[0]), bool(raw["contact"][0])
        if touching:
            self.contact_time[0] += self.sim.dt
            self.collisions[0] += not self.in_contact[0]
        self.in_contact[0] = touching
        goal_offset, arrived = None, False
        if self._task == "goal":
            gx, gy = self.goals[0].tolist()
            ox, oy = gx - x, gy - y
            distance = float(np.hypot(ox, oy))
            reward = PROGRESS_REWARD * (float(self.distance[0]) - distance)
            self.distance[0] = distance
            arrived = distance <= self.opts.goal_tolerance
            if arrived:
                reward += SUCCESS_REWARD
                if math.isnan(self.time_to_goal[0]):
                    self.time_to_goal[0] = steps * self.sim.dt
            goal_offset = (np.array([ox]), np.array([oy]))
        else:
            mid = np.array([a0 + 0.5 * da])
            forward = float(dx * np.cos(mid)[0] + dy * np.sin(mid)[0])
            reward = forward / (self.sim.dt * TOP_SPEED)
        if touching:
            reward -= CONTACT_PENALTY
        terminated = arrived or (touching and self.opts.terminate_on_contact)
        truncated = steps >= self._episode_steps and not terminated
        self.pose, self.raw = raw["pose"], raw
        return (self._observation(raw, goal_offset), np.array([reward]), np.array([terminated]),
                np.array([truncated]))

    def _goal_step(self, pose):
        """(reward (B,), arrived (B,), offsets (dx, dy) (B,) m from the robots to their goals)."""
        dx, dy = self.goals[:, 0] - pose[:, 0], self.goals[:, 1] - pose[:, 1]
        distance = np.hypot(dx, dy)
        reward = PROGRESS_REWARD * (self.distance - distance)
        self.distance = distance
        arrived = distance <= self.opts.goal_tolerance
        if np.count_nonzero(arrived):
            reward += SUCCESS_REWARD * arrived
            first = arrived & np.isnan(self.time_to_goal)
            self.time_to_goal[first] = self.steps[first] * self.sim.dt
        return reward, arrived, (dx, dy)

    def _observation(self, raw, goal_offset=None):
        """The float32 observation dict (B, ...) from the engine's ``raw`` observation; ``goal_offset``:
        (dx, dy) (B,) m from the true poses to the goals, if known."""
        obs = {s: raw[s].astype(np.float32) for s in self._observed}
        obs["odometry"] = raw["odometry"].astype(np.float32)
        if self._task == "goal":
            pose = raw[self._frame]
            if goal_offset is None or self._frame != "pose":
                goal_offset = (self.goals[:, 0] - pose[:, 0], self.goals[:, 1] - pose[:, 1])
            dx, dy = goal_offset
            c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
            goal = np.empty((len(dx), 2), dtype=np.float32)
            goal[:, 0] = c * dx + s * dy
            goal[:, 1] = c * dy - s * dx
            obs["goal"] = goal
        return obs

    def metrics(self, b):
        """navbench's metrics of episode ``b`` so far (names and units as in a run's metrics)."""
        world = self.worlds[b]
        out = {
            "sim_time_s": float(self.steps[b] * self.sim.dt),
            "path_length_m": float(self.path[b]),
            "collisions": int(self.collisions[b]),
            "contact_time_s": float(self.contact_time[b]),
            "time_to_goal_s": float(self.time_to_goal[b]),
            "success": bool(not math.isnan(self.time_to_goal[b])) if self.opts.task == "goal" else None,
            "coverage": float(self.coverage.fraction[b]) if self.coverage is not None else math.nan,
            "world_hash": world.hash,
            "world_seed": world.params.get("seed"),
            "seed": int(self.seeds[b]),
        }
        return out
