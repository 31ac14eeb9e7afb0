"""The coverage kernel against the old 1 cm kernel (commit c46f3fa), on the same recorded poses.

The vacuum set-up (``navbench bench``'s ``vacuum_64`` scenario) is recorded once for ``--steps``
control steps; its lone first robot and all 64 are replayed through both kernels, alternating
(``--repeats`` rounds, medians kept), over the first ``--window`` steps (fresh territory) and the
last ``--window`` steps (after the rest were marked, untimed): the new kernel in the episode loop's
blocks of moves (``navbench.episode.coverage_block``), the old one step by step, as each loop ran
it. Reports us per step and new / old, and each kernel's set-up (building the grid) in ms.

``--against REV`` compares the working tree's kernel with the (block-stepping) kernel of another
revision instead, at 64 worlds, in lockstep: both grids advance over the same steps, each running
``--turn`` steps alone per turn (process time), the turns alternating, so a shared machine's load
falls on both alike (whole separate replays, as above, swing by 20 % under load); every block's
per-move counts and the final counts and swept counts must be identical. A revision whose kernel steps
one move at a time (``--against c46f3fa``, the old kernel) is stepped so, as its loop ran it, in the same
turns; its counts are of another metric (1 cm cells), so only the timing is compared.

    python benchmarks/coverage_kernel.py [--steps 3000] [--window 300] [--repeats 5] [--json]
    python benchmarks/coverage_kernel.py --against main [--steps 3000] [--window 300] [--repeats 2] [--turn 60]
    python benchmarks/coverage_kernel.py --against c46f3fa [--steps 3000] [--window 300] [--repeats 2] [--turn 60]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OLD_COMMIT = "c46f3fa"  # the 1 cm capsule-centre kernel of metric version 2


def old_kernel_module(revision=OLD_COMMIT):
    """navbench/metrics/coverage.py at ``revision`` (default :data:`OLD_COMMIT`), imported as a private module."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(["git", "-C", str(root), "show", f"{revision}:navbench/metrics/coverage.py"],
                            check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "old_coverage.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("_old_coverage", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def record(steps):
    """(worlds, standoffs (64,), poses (steps + 1, 64, 2)) of the vacuum bench scenario's run."""
    from navbench.bench import _Recording

    run = _Recording("vacuum_64", 64, steps)
    return ([ep.world for ep in run.episodes], np.array([ep.standoff for ep in run.episodes]),
            np.array([p[:, :2] for p in run.poses]))


def setup_time(make):
    """Seconds ``make()`` takes to build a grid (an episode's set-up: the new kernel fills small
    worlds' tiles there, the old one built its dense grid)."""
    t0 = time.perf_counter()
    make()
    return time.perf_counter() - t0


def replay_time(make, poses, first, last, block=None):
    """Seconds per step of ``make()``'s grid marking the moves poses[first:last] (after poses[:first],
    untimed): step by step, or ``block`` moves at a time (``update_steps``, as the episode loop does)."""
    grid = make()
    grid.update(poses[0], poses[0])
    if block is None:
        for k in range(first):
            grid.update(poses[k], poses[k + 1])
        t0 = time.perf_counter()
        for k in range(first, last):
            grid.update(poses[k], poses[k + 1])
        return (time.perf_counter() - t0) / (last - first)
    for k in range(0, first, block):
        grid.update_steps(poses[k:min(k + block, first) + 1])
    t0 = time.perf_counter()
    for k in range(first, last, block):
        grid.update_steps(poses[k:min(k + block, last) + 1])
    return (time.perf_counter() - t0) / (last - first)


def compare(worlds, standoffs, poses, window, repeats, log=print):
    """{case: {"new_us", "old_us", "new_over_old"}} for 1 and 64 worlds, fresh and late."""
    from navbench.episode import coverage_block
    from navbench.metrics.coverage import CoverageGrid

    old = old_kernel_module()
    steps = len(poses) - 1
    cases = {}
    for batch in (1, len(worlds)):
        w, s, p = worlds[:batch], standoffs[:batch], np.ascontiguousarray(poses[:, :batch])
        kernels = {"new": lambda: CoverageGrid(w, s), "old": lambda: old.CoverageGrid(w, s)}
        setup = {name: [] for name in kernels}
        for _ in range(repeats):
            for name, make in kernels.items():
                setup[name].append(setup_time(make))
        new, old_t = statistics.median(setup["new"]), statistics.median(setup["old"])
        cases[f"{batch}_setup"] = {"new_ms": new * 1e3, "old_ms": old_t * 1e3}
        log(f"{batch:2d} worlds, set-up: new {new * 1e3:7.1f} ms, old {old_t * 1e3:7.1f} ms")
        for label, (first, last) in (("fresh", (0, window)), ("late", (steps - window, steps))):
            times = {"new": [], "old": []}
            for _ in range(repeats):
                for name, make in kernels.items():
                    times[name].append(replay_time(make, p, first, last, coverage_block(batch) if name == "new" else None))
            new, old_t = statistics.median(times["new"]), statistics.median(times["old"])
            cases[f"{batch}_{label}"] = res = {"new_us": new * 1e6, "old_us": old_t * 1e6,
                                               "new_over_old": new / old_t}
            log(f"{batch:2d} worlds, {label:5s} (steps {first}-{last}): new {res['new_us']:7.1f} us, "
                f"old {res['old_us']:7.1f} us, new/old {res['new_over_old']:.2f}")
    return cases


def _advance(grid, poses, first, last, block):
    """Step ``grid`` over the moves poses[first:last + 1]: ``block`` moves a call (``update_steps``), or,
    for a kernel without it (the old one), move by move; returns the calls' per-move counts (None there)."""
    if not hasattr(grid, "update_steps"):
        for k in range(first, last):
            grid.update(poses[k], poses[k + 1])
        return None
    return [grid.update_steps(poses[k:min(k + block, last) + 1]) for k in range(first, last, block)]


def lockstep(worlds, standoffs, poses, window, repeats, revision, turn, log=print):
    """{case: {"new_us", "rev_us", "new_over_rev", "median_turn"}} for 64 worlds fresh and late: the working
    tree's kernel against ``revision``'s, in the loop's blocks (a kernel without blocks move by move),
    ``turn`` steps a turn, alternating. Two block kernels' counts are checked identical."""
    from navbench.episode import coverage_block
    from navbench.metrics.coverage import CoverageGrid

    rev_grid = old_kernel_module(revision).CoverageGrid
    same_metric = hasattr(rev_grid, "update_steps")  # a block kernel: the same samples, so identical counts
    kernels = {"new": lambda: CoverageGrid(worlds, standoffs, duration=3600.0),
               "rev": (lambda: rev_grid(worlds, standoffs, duration=3600.0)) if same_metric else
               (lambda: rev_grid(worlds, standoffs))}
    block, steps = coverage_block(len(worlds)), len(poses) - 1
    cases = {}
    for label, (first, last) in (("fresh", (0, window)), ("late", (steps - window, steps))):
        total, ratios = dict.fromkeys(kernels, 0.0), []
        for round_ in range(repeats):
            grids = {name: make() for name, make in kernels.items()}
            for grid in grids.values():
                grid.update(poses[0], poses[0])
                _advance(grid, poses, 0, first, block)
            for i, at in enumerate(range(first, last, turn)):
                times, counts = {}, {}
                for name in (list(kernels) if (i + round_) % 2 == 0 else list(kernels)[::-1]):
                    t0 = time.process_time()
                    counts[name] = _advance(grids[name], poses, at, min(at + turn, last), block)
                    times[name] = time.process_time() - t0
                    total[name] += times[name]
                ratios.append(times["new"] / times["rev"])
                if same_metric and not all(np.array_equal(a, b) for a, b in zip(counts["new"], counts["rev"])):
                    raise SystemExit(f"coverage_kernel: per-move counts differ from {revision}'s at steps {at}-{at + turn}")
            if same_metric and not all(np.array_equal(getattr(grids["new"], f), getattr(grids["rev"], f))
                                       for f in ("count", "swept")):
                raise SystemExit(f"coverage_kernel: counts or swept counts differ from {revision}'s")
        new, rev = (total[name] / (repeats * (last - first)) for name in kernels)
        cases[f"{len(worlds)}_{label}"] = res = {"new_us": new * 1e6, "rev_us": rev * 1e6, "new_over_rev": new / rev,
                                                 "median_turn": statistics.median(ratios)}
        log(f"{len(worlds):2d} worlds, {label:5s} (steps {first}-{last}): new {res['new_us']:7.1f} us, {revision} "
            f"{res['rev_us']:7.1f} us, new/{revision} {res['new_over_rev']:.3f} (median turn {res['median_turn']:.3f}), "
            + ("counts identical" if same_metric else "step by step (another metric: counts not compared)"))
    return cases


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--window", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--against", metavar="REV", help="lockstep against this revision's kernel instead of the old one")
    parser.add_argument("--turn", type=int, default=60, help="steps each kernel runs alone per lockstep turn")
    args = parser.parse_args(argv)
    if not 0 < args.window <= args.steps:
        parser.error("--window must be in 1..--steps")
    if args.turn < 1:
        parser.error("--turn must be at least 1")
    if args.against and subprocess.run(["git", "-C", str(Path(__file__).resolve().parents[1]), "rev-parse", "--verify",
                                        "--quiet", f"{args.against}^{{commit}}"], capture_output=True).returncode:
        parser.error(f"--against: no such revision {args.against!r}")
    worlds, standoffs, poses = record(args.steps)
    log = (lambda *_: None) if args.json else print
    if args.against:
        cases = lockstep(worlds, standoffs, np.ascontiguousarray(poses), args.window, args.repeats, args.against,
                         args.turn, log)
    else:
        cases = compare(worlds, standoffs, poses, args.window, args.repeats, log)
    if args.json:
        json.dump(cases, sys.stdout, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
