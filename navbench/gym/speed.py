"""The gymnasium environments' speed, for ``navbench bench`` (scenario "gym"; docs/speed.md).

navbench/Goal-v0 (pymunk, 180-beam lidar, noise on), navbench/Avoid-v0 (IR) and navbench/Coverage-v0
(IR, the coverage grid), worlds from a pool, episodes long enough that no reset falls in a timed
run. Each figure is the median of ``repeats`` rounds in which every contender runs once, so the
machine's drift between rounds cancels in the ratios:

* the single env's step against the lone engine's ``Simulation.step`` (plus what its reward needs);
* the native vector env against gymnasium's ``SyncVectorEnv`` over as many single envs, and
  against ``Simulation.step`` of the same worlds plus what its reward needs (goal distances, the
  forward displacement, the coverage grid's update).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

BATCHES = (1, 64, 1024)
POOL = 16  #: worlds in the pool (shared by every contender)
KWARGS = {"world_pool": POOL, "pool_seed": 2000, "duration": 3600.0, "size": (2.0, 2.0), "clutter": 0.1}


def _actions(n, steps):
    return np.random.default_rng(2000).uniform(-6.28, 6.28, size=(steps, n, 2)).astype(np.float32)


def _timed(step, actions):
    """Seconds per call of ``step(action)`` over ``actions`` (S, ...)."""
    start = time.perf_counter()
    for a in actions:
        step(a)
    return (time.perf_counter() - start) / len(actions)


def _engine(env, n, task):
    """A Simulation of the env's worlds with its sensors, and a step that also computes what ``task``'s
    reward needs: goal distances, the forward displacement, or the coverage grid's update."""
    from navbench.metrics.coverage import COVERAGE_TASKS, CoverageGrid
    from navbench.world.sim import Simulation

    batch = env.batch
    sim = Simulation(batch.worlds, seeds=batch.seeds, sensors=batch.config, physics=batch.opts.physics)
    goals = batch.goals.copy()
    coverage = CoverageGrid(batch.worlds, duration=batch.episode_s) if task in COVERAGE_TASKS else None
    last = [sim.observe()["pose"]]
    if coverage is not None:
        coverage.update(last[0][:, :2], last[0][:, :2])

    def step(action):
        pose = sim.step(action.reshape(n, 2).astype(float))["pose"]
        old, last[0] = last[0], pose
        if task == "goal":
            return np.hypot(pose[:, 0] - goals[:, 0], pose[:, 1] - goals[:, 1])
        if task == "coverage":
            return coverage.update(old[:, :2], pose[:, :2])
        delta = pose - old
        mid = old[:, 2] + 0.5 * delta[:, 2]
        return delta[:, 0] * np.cos(mid) + delta[:, 1] * np.sin(mid)

    return sim, step


def gym_result(steps=60, repeats=3, batches=None, task="goal", log=print):
    """{"rows": {batch: seconds per step of each contender}, "ratios": {...}} of ``task``'s env
    (goal: 180-beam lidar; avoid and coverage: IR)."""
    import gymnasium

    from navbench.gym import NavEnv, NavVectorEnv

    rows = {}
    for n in BATCHES if batches is None else batches:
        n_steps = max(5, int(steps * min(1.0, 64 / n))) if n > 1 else 5 * steps
        actions = _actions(n, n_steps)
        contenders = {}
        if n == 1:
            env = NavEnv(task, **KWARGS)
            env.reset(seed=2000)
            contenders["env"] = env.step
        else:
            env = NavVectorEnv(num_envs=n, task=task, **KWARGS)
            env.reset(seed=2000)
            contenders["vector_env"] = env.step
            if n <= 64:
                sync = gymnasium.vector.SyncVectorEnv([lambda: NavEnv(task, **KWARGS)] * n)
                sync.reset(seed=2000)
                contenders["sync_vector_env"] = sync.step
        sim, engine_step = _engine(env, n, task)
        contenders["engine"] = engine_step
        times = {k: [] for k in contenders}
        for _ in range(repeats):
            for name, step in contenders.items():
                times[name].append(_timed(step, actions[:, 0] if n == 1 else actions))
        rows[n] = {k: statistics.median(v) for k, v in times.items()}
        log(f"gym {task} @{n}: " + ", ".join(f"{k} {n / t:,.0f} robot-steps/s" for k, t in rows[n].items()))
        env.close()
        sim.close()
    ratios = {}
    if 1 in rows:
        ratios[f"gym_{task}_env_over_engine@1"] = rows[1]["env"] / rows[1]["engine"]
    for n in rows:
        if n > 1:
            ratios[f"gym_{task}_vector_over_engine@{n}"] = rows[n]["vector_env"] / rows[n]["engine"]
            if "sync_vector_env" in rows[n]:
                ratios[f"gym_{task}_vector_speedup_over_sync@{n}"] = rows[n]["sync_vector_env"] / rows[n]["vector_env"]
    return {"rows": rows, "ratios": ratios}
