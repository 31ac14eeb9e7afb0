"""Where a vacuum sweep's time goes: CPU time per robot-step of each method, by component.

For each method of ``--config`` (default ``configs/vacuum.yaml``), one engine batch of all its runs
(one per world of the config, on the config's physics) runs for ``--seconds`` simulated seconds
(default 120) through ``navbench.episode.run_episodes``, as a sweep's worker runs it. Each component
is timed in CPU time (``time.process_time``) by a wrapper around its call: the controller's ``act``,
the IR cast (``Simulation._ir``), the rest of the sensors (``observe``: noise, copies), physics,
odometry, the rest of the engine step (``Simulation.step``'s checks and copies), the coverage kernel
(``_BatchCoverage.steps``), the motion metrics, the coverage thresholds and the recorder; "loop" is
the rest of the episode loop's CPU time. Resets (a planner's plan) and set-up (engine, coverage
masks, result rows; with ``--after``, the untimed first seconds too) are reported apart, in CPU s.
Figures are us per robot-step: CPU seconds / (robots x steps, finished robots included).

    python benchmarks/sweep_profile.py [--algorithms a,b] [--seconds 120] [--after 0] [--worlds N] [--cprofile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from dataclasses import replace

from navbench import episode as episode_mod
from navbench.algorithms import registry
from navbench.metrics.motion import MotionMetrics
from navbench.sweep import check
from navbench.sweep.runner import episode_of
from navbench.world import sim as sim_mod

COMPONENTS = ("act", "ir", "sensors", "physics", "odometry", "step", "coverage", "motion", "thresholds",
              "recorder", "loop")


class _Clock:
    """Exclusive CPU seconds by component: a timed call's time goes to its component, less the time
    of the timed calls inside it."""

    def __init__(self):
        self.seconds = dict.fromkeys(COMPONENTS + ("reset", "batch", "simulation"), 0.0)  # "simulation": the loop
        self._stack = []
        self.on = True  # accumulating (see ``--after``)

    def wrap(self, name, fn):
        def timed(*args, **kwargs):
            if not self.on:
                return fn(*args, **kwargs)
            self._stack.append(0.0)
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = time.process_time() - t0
                inner = self._stack.pop()
                self.seconds[name] += spent - inner
                if self._stack:
                    self._stack[-1] += spent
        return timed


def _patch(clock, after_steps=0):
    """Wrap the components' functions (module and class attributes); returns a function undoing it."""
    saved = []

    def put(owner, attr, name):
        saved.append((owner, attr, vars(owner).get(attr)))
        setattr(owner, attr, clock.wrap(name, getattr(owner, attr)))

    for attr, name in (("_ir", "ir"), ("observe", "sensors"), ("step", "step")):
        put(sim_mod.Simulation, attr, name)
    if after_steps:  # the clock starts once the batch has run ``after_steps`` steps
        timed_step = sim_mod.Simulation.step

        def step(self, wheels, active=None):
            if self.step_count == after_steps:
                clock.on = True
                clock.started = time.process_time()
            return timed_step(self, wheels, active)
        sim_mod.Simulation.step = step
    put(episode_mod._BatchCoverage, "steps", "coverage")
    put(episode_mod._BatchCoverage, "__init__", "batch")  # the coverage masks (cached by world in a process)
    put(episode_mod, "_result", "batch")  # the result rows
    put(MotionMetrics, "update", "motion")
    put(episode_mod._CoverageTimes, "update", "thresholds")
    for attr in ("sample", "fill", "finish"):
        put(episode_mod._Recorder, attr, "recorder")
    original_run = episode_mod._run_simulation

    def run_simulation(items, sim, dt, hooks=None):
        clock.on = not after_steps
        sim.physics.step = clock.wrap("physics", sim.physics.step)
        sim.odometry.update = clock.wrap("odometry", sim.odometry.update)
        for cls in dict.fromkeys(type(it[2]) for it in items):
            put(cls, "act", "act")
            put(cls, "reset", "reset")
        if not after_steps:
            return clock.wrap("simulation", original_run)(items, sim, dt, hooks)
        out = original_run(items, sim, dt, hooks)  # the loop's time: from the start of the clock
        clock.seconds["simulation"] += time.process_time() - clock.started - sum(
            clock.seconds[c] for c in COMPONENTS + ("reset", "batch") if c != "loop")
        return out

    episode_mod._run_simulation = run_simulation

    def undo():
        episode_mod._run_simulation = original_run
        for owner, attr, original in reversed(saved):
            if original is None:
                delattr(owner, attr)
            else:
                setattr(owner, attr, original)
    return undo


def method_episodes(checked, algorithm, seconds, worlds=None):
    """The runs of ``algorithm`` (the first ``worlds`` of them) of a config (``checked``:
    :func:`navbench.sweep.check`'s answer), cut to ``seconds``."""
    config, runs, _, _ = checked
    mine = [r for r in runs if r.algorithm.label == algorithm][:worlds]
    built = {}
    episodes = []
    for run in mine:
        key = (run.world.label, run.world.name, run.world_seed)
        if key not in built:
            built[key] = run.world.build(run.world_seed)
        episodes.append(replace(episode_of(run, built[key], config.trajectory_hz), duration=seconds))
    return episodes


def profile_method(episodes, profile=False, after=0.0):
    """{component: us per robot-step, ...} of one batch of ``episodes`` (from ``after`` s of simulated
    time on), plus CPU seconds of set-up, resets and the whole call; with ``profile``, also cProfile's
    25 costliest functions (text)."""
    clock = _Clock()
    after_steps = round(after / episodes[0].dt)
    undo = _patch(clock, after_steps)
    profiler = cProfile.Profile() if profile else None
    try:
        t0 = time.process_time()
        if profiler:
            profiler.enable()
        results = episode_mod.run_episodes(episodes, memory=None)
        if profiler:
            profiler.disable()
        total = time.process_time() - t0
    finally:
        undo()
    s = clock.seconds
    s["loop"] = s["simulation"]  # the loop's own time: the timed calls inside it are excluded
    robot_steps = sum(max(0, round(r.metrics["sim_time_s"] / r.episode.dt) - after_steps) for r in results)
    lockstep = len(results) * (max(round(r.metrics["sim_time_s"] / r.episode.dt) for r in results) - after_steps)
    row = {c: 1e6 * s[c] / lockstep for c in COMPONENTS}
    row["total"] = sum(row[c] for c in COMPONENTS)
    row.update(reset_s=s["reset"], setup_s=total - s["reset"] - sum(s[c] for c in COMPONENTS), call_s=total, robots=len(results),
               active_share=robot_steps / lockstep)
    text = None
    if profiler:
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(25)
        text = out.getvalue()
    return row, text


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/vacuum.yaml")
    parser.add_argument("--algorithms", default=None, help="comma-separated labels (default: all of the config's)")
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per run")
    parser.add_argument("--worlds", type=int, default=None, help="at most this many runs per method")
    parser.add_argument("--after", type=float, default=0.0, help="time only from this simulated second on")
    parser.add_argument("--cprofile", action="store_true", help="also print cProfile's costliest functions")
    args = parser.parse_args(argv)
    checked = check(args.config)
    config = checked[0]
    names = args.algorithms.split(",") if args.algorithms else [a.label for a in config.algorithms]
    registry.get(names[0])
    print(f"{'method':22}" + "".join(f"{c:>11}" for c in COMPONENTS) + f"{'total':>9}  robots active reset_s setup_s")
    for name in names:
        row, text = profile_method(method_episodes(checked, name, args.seconds, args.worlds), args.cprofile,
                                   args.after)
        print(f"{name:22}" + "".join(f"{row[c]:11.1f}" for c in COMPONENTS) + f"{row['total']:9.1f}"
              f"  {row['robots']:6d} {row['active_share']:6.2f} {row['reset_s']:7.1f} {row['setup_s']:7.1f}",
              flush=True)
        if text:
            print(text, flush=True)


if __name__ == "__main__":
    main()
