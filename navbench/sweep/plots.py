"""Sweep plots (matplotlib, headless), rebuilt from the stored tables alone.

* ``coverage_<condition>.png``: coverage vs simulated time per algorithm, mean
  with a 95 % confidence band of the mean (normal approximation);
* ``trajectories_<condition>.png``: per algorithm, its best and worst run of the condition
  (by SPL where the task has a goal, else coverage), each over its own world;
* ``heatmap_<condition>.png``: over the condition's most-run world, where each algorithm's robots
  spent their time (mean seconds per run in each 10 cm cell, log colour scale with a colour bar);
* ``goal_<condition>.png``: success rate (95 % Wilson interval) and path length (median,
  quartiles), where the task has a goal.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from navbench.plot import _pyplot, draw_world
from navbench.sweep.config import label_slug


def _worlds(out):
    from navbench.world import World

    worlds = {}
    folder = Path(out) / "worlds"
    if folder.is_dir():
        for path in folder.glob("*.geojson"):
            worlds[path.stem] = World.from_geojson(path)
    return worlds


def write_plots(out, runs, coverage, trajectories, pool=None):
    """Write every plot for the runs that succeeded; returns the list of files written.

    ``trajectories``: a function of a set of run ids returning their rows of the trajectories table
    (picklable where ``pool`` is given). ``pool``: an executor (:mod:`navbench.sweep.executors`) that
    draws the conditions in its workers, one condition a task (each figure is drawn from the same
    rows by the same code whatever the worker count: the same files); else they are drawn here.
    """
    folder = Path(out) / "plots"
    folder.mkdir(exist_ok=True)
    ok = runs[runs["status"] == "ok"]
    worlds = _worlds(out)
    jobs = []
    for condition, group in ok.groupby("condition", sort=True):
        cov = coverage[coverage["run_id"].isin(set(group["run_id"]))].merge(group[["run_id", "algorithm"]],
                                                                            on="run_id")
        used = {h: worlds[h] for h in group["world_hash"].astype(str).unique() if h in worlds}
        jobs.append((folder, condition, group, cov, used, trajectories))
    if pool is None or pool.workers == 1 or len(jobs) <= 1:
        by_condition = dict(_condition_plots(job) for job in jobs)
    else:
        with contextlib.closing(pool.map(_condition_plots, jobs)) as results:
            by_condition = dict(results)  # the workers' answers come as they finish
    return [path for job in jobs for path in by_condition[job[1]] if path]


def _condition_plots(job):
    """Draw one condition's figures; (condition, the files written, None where a figure had nothing
    to draw). ``job``: (folder, condition, its runs, its coverage rows with their algorithm, the
    worlds by hash, the trajectories reader)."""
    folder, condition, group, cov, worlds, trajectories = job
    plt = _pyplot()
    slug = label_slug(condition)  # the names the config checked to be distinct
    written = [_coverage_plot(plt, cov, condition, folder / f"coverage_{slug}.png")]
    traj = trajectories(_plotted_runs(group, worlds))  # only what is drawn: the table can be large
    algorithm_of = dict(zip(group["run_id"], group["algorithm"]))
    traj = traj.assign(algorithm=traj["run_id"].map(algorithm_of))  # a categorical run_id maps per category
    if worlds:
        written.append(_trajectory_plot(plt, group, traj, worlds, condition, folder / f"trajectories_{slug}.png"))
        written.append(_heatmap(plt, group, traj, worlds, condition, folder / f"heatmap_{slug}.png"))
    if group["success"].notna().any():
        written.append(_goal_plot(plt, group, condition, folder / f"goal_{slug}.png"))
    return condition, written


def _panels(plt, n, width, height):
    """A figure with ``n`` panels, at most three a row: (fig, axes (n,))."""
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, axes.ravel()[:n]


TRAJECTORY_LAYOUT = (0.6, 0.15, 0.6, 0.75, 0.35, 0.95)  #: in: left, right, bottom, top margins, gaps across, down
HEATMAP_LAYOUT = (0.5, 0.7, 0.6, 0.6, 0.9, 0.8)  #: in: the same, room for each panel's colour bar


def _save(plt, fig, path, title, dpi=100, layout=None):
    """Title ``fig``, lay it out (``layout``: fixed margins and gaps, see :func:`_fixed_layout`; else
    ``tight_layout``), write it to ``path`` and close it."""
    if layout is None:
        fig.suptitle(title)
        fig.tight_layout()
    else:
        fig.suptitle(title, y=1 - 0.1 / fig.get_size_inches()[1])  # 0.1 in from the top, whatever the height
        _fixed_layout(fig, *layout)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _fixed_layout(fig, left, right, bottom, top, across, down):
    """Place a grid of panels with margins and gaps in inches (about what ``tight_layout`` finds for
    the many-panel figures, which it measures by drawing them once more: 1-2 s of a 20-panel figure)."""
    rows, cols = fig.axes[0].get_subplotspec().get_topmost_subplotspec().get_gridspec().get_geometry()
    width, height = fig.get_size_inches()
    panel_w = (width - left - right - (cols - 1) * across) / cols
    panel_h = (height - bottom - top - (rows - 1) * down) / rows
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=across / panel_w, hspace=down / panel_h)


def _coverage_plot(plt, cov, condition, path):
    if cov.empty:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for algorithm, part in cov.groupby("algorithm", sort=True):
        stats = part.groupby("t")["coverage"].agg(["mean", "std", "count"])
        half = 1.96 * stats["std"].fillna(0) / np.sqrt(stats["count"])
        ax.plot(stats.index / 60.0, 100 * stats["mean"], label=algorithm)
        ax.fill_between(stats.index / 60.0, 100 * (stats["mean"] - half), 100 * (stats["mean"] + half), alpha=0.2)
    ax.set_xlabel("simulated time (min)")
    ax.set_ylabel("coverage (% of coverable area)")
    ax.set_ylim(0, 100)
    ax.set_title(f"coverage over time: {condition} (mean, 95 % CI)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _score(group):
    """The column that ranks a condition's runs (higher is better): SPL with a goal, else coverage where
    it is measured (coverage tasks), else the distance driven."""
    if group["success"].notna().any():
        return "spl"
    return "coverage" if group["coverage"].notna().any() else "path_length_m"


def _plotted_runs(group, worlds):
    """The run ids whose trajectories a condition's plots draw: each algorithm's best and worst run
    (:func:`_extremes`) and the runs of the heat map's world (:func:`_heatmap_runs`)."""
    ids = {run["run_id"] for _, runs in _extremes(group, worlds) for run in (runs.iloc[0], runs.iloc[-1])}
    return ids | set(_heatmap_runs(group, worlds)[1]["run_id"])


def _extremes(group, worlds):
    """[(algorithm, its runs on known worlds ranked worst first by :func:`_score`)], by algorithm."""
    ranked = group[group["world_hash"].astype(str).isin(worlds)].sort_values([_score(group), "run_id"],
                                                                            na_position="first")
    return [(algorithm, ranked[ranked["algorithm"] == algorithm]) for algorithm in sorted(ranked["algorithm"].unique())]


def _heatmap_runs(group, worlds):
    """(world hash, its runs): the heat map's world, the condition's most-run known world (None, no runs if none)."""
    counts = group[group["world_hash"].astype(str).isin(worlds)]["world_hash"].astype(str).value_counts()
    if counts.empty:
        return None, group.iloc[:0]
    return counts.index[0], group[group["world_hash"].astype(str) == counts.index[0]]


def _trajectory_plot(plt, group, traj, worlds, condition, path):
    """Per algorithm (a row), its best and worst run of the condition by :func:`_score`, each drawn
    over its own world: a condition of many worlds fits one picture."""
    score = _score(group)
    extremes = _extremes(group, worlds)
    if not extremes:
        return None
    fig, axes = plt.subplots(len(extremes), 2, figsize=(8, 4 * len(extremes)), squeeze=False)
    for row, (algorithm, runs) in zip(axes, extremes):
        for ax, (label, run) in zip(row, (("best", runs.iloc[-1]), ("worst", runs.iloc[0]))):
            draw_world(worlds[str(run["world_hash"])], ax)
            t = traj[traj["run_id"] == run["run_id"]]
            ax.plot(t["x"], t["y"], lw=0.6, color="tab:blue", zorder=6)
            where = "" if _missing(run["world_seed"]) else f"world seed {int(run['world_seed'])}, "
            ax.set_title(f"{algorithm}, {label} of {len(runs)}: {score} {run[score]:.2f}\n({where}seed {run['seed']})",
                         fontsize=9)
    return _save(plt, fig, path, f"best and worst runs: {condition}", layout=TRAJECTORY_LAYOUT)


def _missing(value):
    return value is None or (isinstance(value, float) and np.isnan(value))


def _heatmap(plt, group, traj, worlds, condition, path):
    """Mean time per run (s) in each 10 cm cell of the condition's most-run world, per algorithm,
    over the world (log colour scale)."""
    from matplotlib.colors import LogNorm

    world_hash, runs = _heatmap_runs(group, worlds)
    if traj.empty or world_hash is None:
        return None
    world = worlds[world_hash]
    traj = traj[traj["run_id"].isin(set(runs["run_id"]))].sort_values(["run_id", "t"])
    # each sample stands for the time until the run's next one
    dwell = (traj.groupby("run_id", observed=True)["t"].shift(-1) - traj["t"]).fillna(0.0)
    algorithms = sorted(traj["algorithm"].unique())
    xmin, ymin, xmax, ymax = world.bounds
    bins = (max(10, int((xmax - xmin) / 0.1)), max(10, int((ymax - ymin) / 0.1)))
    hists = {}
    for algorithm in algorithms:
        part = traj["algorithm"] == algorithm
        hist, _, _ = np.histogram2d(traj.loc[part, "x"], traj.loc[part, "y"], bins=bins,
                                    range=[[xmin, xmax], [ymin, ymax]], weights=dwell[part])
        hists[algorithm] = hist.T / max(1, runs[runs["algorithm"] == algorithm]["run_id"].nunique())
    positive = np.concatenate([h[h > 0] for h in hists.values()])
    if len(positive) == 0:
        return None
    norm = LogNorm(vmin=max(positive.min(), positive.max() * 1e-4), vmax=positive.max())
    fig, axes = _panels(plt, len(algorithms), 4.8, 4.2)
    for ax, algorithm in zip(axes, algorithms):
        draw_world(world, ax, robot=False)
        image = ax.imshow(np.ma.masked_less_equal(hists[algorithm], 0), origin="lower", extent=(xmin, xmax, ymin, ymax),
                          cmap="magma_r", norm=norm, alpha=0.85, zorder=7, interpolation="nearest")
        ax.set_title(f"{algorithm} ({runs[runs['algorithm'] == algorithm]['run_id'].nunique()} runs)", fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="mean time per run in the 10 cm cell (s)")
    return _save(plt, fig, path, f"time spent: {condition}, world {world_hash}", layout=HEATMAP_LAYOUT)


def _goal_plot(plt, group, condition, path):
    """Success rate with its 95 % Wilson interval, and path length (median, quartiles), per algorithm
    whose runs measure success (a condition may mix goal and coverage runs)."""
    group = group[group["success"].notna()]
    stats = group.groupby("algorithm").agg(wins=("success", "sum"), n=("success", "count"),
                                           median=("path_length_m", "median"),
                                           q1=("path_length_m", lambda x: x.quantile(0.25)),
                                           q3=("path_length_m", lambda x: x.quantile(0.75)))
    rate = stats["wins"].astype(float) / stats["n"].clip(lower=1)
    lo, hi = _wilson(stats["wins"].astype(float).to_numpy(), stats["n"].to_numpy())
    many = len(stats) > 12  # e.g. a noise sweep's labels: panels one above the other, labels upright
    shape, size = ((2, 1), (max(9.0, 0.3 * len(stats)), 9.0)) if many else ((1, 2), (9.0, 3.8))
    fig, (a1, a2) = plt.subplots(*shape, figsize=size)
    errors = np.clip(np.array([rate - lo, hi - rate]), 0, None)  # rounding leaves hi a hair below a rate of 1
    a1.bar(stats.index, 100 * rate, yerr=100 * errors, capsize=3)
    a1.set_ylabel("success (%, 95 % interval)")
    a1.set_ylim(0, 100)
    a2.bar(stats.index, stats["median"], yerr=[stats["median"] - stats["q1"], stats["q3"] - stats["median"]],
           capsize=3)
    a2.set_ylabel("path length (m, median and quartiles)")
    for ax in (a1, a2):
        ax.tick_params(axis="x", rotation=90 if many else 30)
    n = int(stats["n"].sum())
    worlds = group["world_hash"].nunique()
    return _save(plt, fig, path, f"goal reaching: {condition} ({n} runs in {worlds} worlds)", dpi=110)


def _wilson(wins, n, z=1.96):
    """The Wilson score interval (lo, hi) of success rates ``wins / n`` (arrays)."""
    n = np.maximum(n, 1)
    p = wins / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return np.clip(centre - half, 0, 1), np.clip(centre + half, 0, 1)
