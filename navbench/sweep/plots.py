"""Sweep plots (matplotlib, headless), rebuilt from the stored tables alone.

* ``coverage_<condition>.png``: coverage vs simulated time per algorithm, mean
  with a 95 % confidence band of the mean (normal approximation);
* ``trajectories_<condition>.png``: one example run per algorithm over its world;
* ``heatmap_<condition>.png``: where each algorithm's robots spent their time;
* ``goal_<condition>.png``: success rate and path length, where the task has a goal.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from navbench.plot import _pyplot, draw_world


def _slug(text):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "condition"


def _worlds(out):
    from navbench.world import World

    worlds = {}
    folder = Path(out) / "worlds"
    if folder.is_dir():
        for path in folder.glob("*.geojson"):
            worlds[path.stem] = World.from_geojson(path)
    return worlds


def write_plots(out, runs, coverage, trajectories):
    """Write every plot for the runs that succeeded; returns the list of files written.

    ``trajectories``: a function of a set of run ids returning their rows of the trajectories table.
    """
    folder = Path(out) / "plots"
    folder.mkdir(exist_ok=True)
    plt = _pyplot()
    ok = runs[runs["status"] == "ok"]
    worlds = _worlds(out)
    written = []
    for condition, group in ok.groupby("condition", sort=True):
        slug = _slug(condition)
        ids = set(group["run_id"])
        cov = coverage[coverage["run_id"].isin(ids)].merge(group[["run_id", "algorithm"]], on="run_id")
        written.append(_coverage_plot(plt, cov, condition, folder / f"coverage_{slug}.png"))
        traj = trajectories(ids)
        algorithm_of = dict(zip(group["run_id"], group["algorithm"]))
        traj = traj.assign(algorithm=traj["run_id"].map(algorithm_of))  # a categorical run_id maps per category
        world = worlds.get(str(group["world_hash"].iloc[0]))
        if world is not None:
            written.append(_trajectory_plot(plt, group, traj, world, condition,
                                            folder / f"trajectories_{slug}.png"))
            written.append(_heatmap(plt, traj, world, condition, folder / f"heatmap_{slug}.png"))
        if group["success"].notna().any():
            written.append(_goal_plot(plt, group, condition, folder / f"goal_{slug}.png"))
    return [w for w in written if w]


def _panels(plt, n, width, height):
    """A figure with ``n`` panels, at most three a row: (fig, axes (n,))."""
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, axes.ravel()[:n]


def _save(plt, fig, path, title, dpi=100):
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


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


def _trajectory_plot(plt, group, traj, world, condition, path):
    same_world = group[group["world_hash"] == group["world_hash"].iloc[0]]
    first = same_world.sort_values(["algorithm", "seed"]).groupby("algorithm").head(1)
    fig, axes = _panels(plt, len(first), 4.5, 4.5)
    for ax, (_, run) in zip(axes, first.iterrows()):
        draw_world(world, ax)
        t = traj[traj["run_id"] == run["run_id"]]
        ax.plot(t["x"], t["y"], lw=0.6, color="tab:blue", zorder=6)
        ax.set_title(f"{run['algorithm']} (seed {run['seed']})", fontsize=9)
    return _save(plt, fig, path, f"example trajectories: {condition}")


def _heatmap(plt, traj, world, condition, path):
    if traj.empty:
        return None
    algorithms = sorted(traj["algorithm"].unique())
    xmin, ymin, xmax, ymax = world.bounds
    bins = (max(10, int((xmax - xmin) / 0.1)), max(10, int((ymax - ymin) / 0.1)))
    fig, axes = _panels(plt, len(algorithms), 4.5, 4.2)
    for ax, algorithm in zip(axes, algorithms):
        part = traj[traj["algorithm"] == algorithm]
        hist, xe, ye = np.histogram2d(part["x"], part["y"], bins=bins, range=[[xmin, xmax], [ymin, ymax]])
        ax.imshow(np.log1p(hist.T), origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="magma")
        ax.set_title(algorithm, fontsize=9)
        ax.set_aspect("equal")
    return _save(plt, fig, path, f"time spent (log samples per 10 cm cell): {condition}")


def _goal_plot(plt, group, condition, path):
    stats = group.groupby("algorithm").agg(success=("success", "mean"), path=("path_length_m", "median"))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    a1.bar(stats.index, 100 * stats["success"].astype(float))
    a1.set_ylabel("success (%)")
    a1.set_ylim(0, 100)
    a2.bar(stats.index, stats["path"])
    a2.set_ylabel("median path length (m)")
    for ax in (a1, a2):
        ax.tick_params(axis="x", rotation=30)
    return _save(plt, fig, path, f"goal reaching: {condition}", dpi=110)
