"""Sweep plots summarise a condition of many worlds: best and worst runs over their own worlds,
time spent over the world with a colour bar in seconds, success with its interval."""

import numpy as np
import pandas as pd
import pytest

from navbench.sweep import plots
from navbench.world import random_world


@pytest.fixture
def condition(tmp_path):
    worlds = [random_world(1800 + i, size=(1.0, 1.0)) for i in range(3)]
    (tmp_path / "worlds").mkdir()
    for w in worlds:
        w.to_geojson(tmp_path / "worlds" / f"{w.hash}.geojson")
    rows, traj = [], []
    rng = np.random.default_rng(1800)
    for i, (algorithm, w, seed) in enumerate((a, w, s) for a in ("bug2", "random") for w in worlds for s in (1, 2)):
        run_id = f"r{i:02d}"
        rows.append({"run_id": run_id, "status": "ok", "condition": "rooms", "algorithm": algorithm,
                     "world_hash": w.hash, "world_seed": w.params["seed"], "seed": seed, "success": i % 3 != 0,
                     "spl": 0.1 * i, "coverage": 0.05 * i, "path_length_m": 1.0 + i})
        t = np.arange(0, 10.0, 0.5)  # 2 Hz samples
        x0, y0 = w.start[:2]
        traj.append(pd.DataFrame({"run_id": run_id, "t": t, "x": x0 + 0.01 * rng.standard_normal(len(t)),
                                  "y": y0 + 0.01 * rng.standard_normal(len(t)), "theta": 0.0}))
    runs = pd.DataFrame(rows)
    traj = pd.concat(traj, ignore_index=True)
    coverage = pd.DataFrame({"run_id": runs["run_id"], "t": 0.0, "coverage": 0.0})
    return tmp_path, runs, coverage, traj


def test_condition_plots_summarise_many_worlds(condition, monkeypatch):
    out, runs, coverage, traj = condition
    figures = {}

    def keep(plt, fig, path, title, dpi=100, layout=None):
        figures[path.name.split("_")[0]] = (fig, title)
        return path

    monkeypatch.setattr(plots, "_save", keep)
    written = plots.write_plots(out, runs, coverage, lambda ids: traj[traj["run_id"].isin(ids)])
    assert {p.name.split("_")[0] for p in written} == {"coverage", "trajectories", "heatmap", "goal"}

    fig, title = figures["trajectories"]
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 4  # two algorithms x (best, worst)
    assert titles[0].startswith("bug2, best of 6: spl 0.50") and titles[1].startswith("bug2, worst of 6: spl 0.00")
    assert titles[2].startswith("random, best of 6: spl 1.10")

    fig, title = figures["heatmap"]
    bars = [ax for ax in fig.axes if ax.get_ylabel().endswith("(s)")]
    assert len(bars) == 2 and "mean time per run" in bars[0].get_ylabel()
    panels = [ax for ax in fig.axes if ax not in bars]
    world_hash = title.rsplit(" ", 1)[1]
    for ax in panels:  # each panel's cells add up to the time of a run: every sample is inside the world
        grid = ax.images[0].get_array()
        assert float(grid.sum()) == pytest.approx(9.5)  # 20 samples at 2 Hz: 19 intervals of 0.5 s
        assert len(ax.patches) > 0  # the world is drawn under the cells
    assert world_hash in set(runs["world_hash"])

    fig, title = figures["goal"]
    assert "12 runs in 3 worlds" in title
    errors = [c for c in fig.axes[0].containers if hasattr(c, "lines") and c.lines]
    assert errors  # success bars carry their interval


def test_wilson_interval():
    lo, hi = plots._wilson(np.array([0.0, 5.0, 10.0]), np.array([10, 10, 10]))
    assert lo[0] == 0 and hi[0] == pytest.approx(0.2775, abs=1e-3)
    assert lo[1] == pytest.approx(0.2366, abs=1e-3) and hi[1] == pytest.approx(0.7634, abs=1e-3)
    assert hi[2] == 1 and lo[2] == pytest.approx(0.7225, abs=1e-3)


def test_runs_are_ranked_by_spl_coverage_or_distance_as_the_condition_measures(condition):
    """A condition without a goal whose tasks measure no coverage (avoid, line, wall) ranks by distance."""
    _, runs, _, _ = condition
    assert plots._score(runs) == "spl"
    no_goal = runs.assign(success=None)
    assert plots._score(no_goal) == "coverage"
    assert plots._score(no_goal.assign(coverage=np.nan)) == "path_length_m"


def test_the_goal_plot_of_a_condition_mixing_tasks_draws_its_goal_runs_only(tmp_path, monkeypatch):
    """A maps condition runs coverage methods (success None) beside goal methods; a goal method that
    always succeeds has a Wilson interval whose upper end rounds a hair below its rate of 1."""
    runs = pd.DataFrame({"algorithm": ["bcd"] * 6 + ["tangent_bug"] * 6 + ["bug2"] * 6,
                         "success": [None] * 6 + [False] * 6 + [True] * 6,
                         "path_length_m": np.linspace(1.0, 3.0, 18), "world_hash": ["w1", "w2"] * 9})
    _, hi = plots._wilson(np.full(1, 6.0), np.full(1, 6))
    assert hi[0] < 1.0  # the case drawn below: an error bar a hair below zero before the clip
    drawn = {}
    save = plots._save
    monkeypatch.setattr(plots, "_save", lambda plt, fig, path, title, dpi=100: (
        drawn.update(title=title, ticks=[t.get_text() for t in fig.axes[0].get_xticklabels()]),
        save(plt, fig, path, title, dpi))[1])
    written = plots._goal_plot(plots._pyplot(), runs, "flat", tmp_path / "goal_flat.png")
    assert written and (tmp_path / "goal_flat.png").stat().st_size > 0
    assert drawn["ticks"] == ["bug2", "tangent_bug"] and "(12 runs in 2 worlds)" in drawn["title"]


def test_one_patch_per_colour_fills_overlaps_and_leaves_holes():
    from shapely.geometry import Polygon, box

    from navbench.plot import _draw_polygons, _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(2, 1), dpi=50)
    clockwise = Polygon([(1, 0), (1, 2), (3, 2), (3, 0)])  # overlaps the box below, wound the other way
    ring = box(4, 0, 7, 3).difference(box(5, 1, 6, 2))  # a hole in the middle
    _draw_polygons(ax, [box(0, 0, 2, 2), clockwise, ring], "k")
    ax.set_xlim(0, 8)
    ax.set_ylim(0, 4)
    ax.set_position([0, 0, 1, 1])
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[:, :, 0]
    plt.close(fig)

    def pixel(x, y):  # data (m) -> the image's red channel there
        return image[int((1 - y / 4) * image.shape[0]), int(x / 8 * image.shape[1])]

    assert pixel(1.5, 1.0) == 0  # the overlap is filled
    assert pixel(0.5, 1.0) == 0 and pixel(2.5, 1.0) == 0
    assert pixel(5.5, 1.5) == 255  # the hole is not
    assert pixel(4.5, 1.5) == 0 and pixel(7.5, 1.5) == 255


@pytest.mark.parametrize("rows", [1, 4])
def test_fixed_layout_keeps_every_title_in_the_figure_and_clear_of_the_others(rows):
    from navbench.plot import _pyplot, draw_world

    plt = _pyplot()
    world = random_world(1500, size=(5.0, 5.0), clutter=0.1)
    fig, axes = plt.subplots(rows, 2, figsize=(8, 4 * rows), squeeze=False)
    for ax in axes.ravel():
        draw_world(world, ax)
        ax.set_title("algorithm, best of 6: coverage 0.50\n(world seed 2000, seed 0)", fontsize=9)
    fig.suptitle("best and worst runs: clutter 0.10", y=1 - 0.1 / fig.get_size_inches()[1])
    plots._fixed_layout(fig, *plots.TRAJECTORY_LAYOUT)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    texts = [fig._suptitle] + [ax.title for ax in fig.axes]
    boxes = [t.get_window_extent(renderer) for t in texts]
    boxes += [ax.get_tightbbox(renderer) for ax in fig.axes]  # each panel with its tick labels
    plt.close(fig)
    for b in boxes:
        assert page.x0 <= b.x0 and b.x1 <= page.x1 and page.y0 <= b.y0 and b.y1 <= page.y1
    panels = boxes[len(texts):]
    for i, a in enumerate(panels):
        assert not boxes[0].overlaps(a)  # the figure's title is above every panel
        for b in panels[i + 1:]:
            assert not a.overlaps(b)


def _rows_of(traj, run_ids):
    return traj[traj["run_id"].isin(run_ids)]


class _ShuffledPool:
    """A pool's contract in this process: each task pickled there and back, answers in reverse order."""

    workers = 2
    tasks = 0

    def map(self, fn, jobs):
        import pickle

        self.tasks += len(jobs)
        for job in reversed(pickle.loads(pickle.dumps(jobs))):
            yield pickle.loads(pickle.dumps(pickle.loads(pickle.dumps(fn))(job)))


def test_plots_drawn_by_a_pool_are_the_same_files_in_the_same_order(condition, tmp_path_factory):
    import functools
    import shutil

    out, runs, coverage, traj = condition
    runs = runs.assign(condition=np.where(runs["algorithm"] == "bug2", "rooms", "more rooms"))
    reader = functools.partial(_rows_of, traj)
    here = plots.write_plots(out, runs, coverage, reader)
    copies = tmp_path_factory.mktemp("here")
    for path in here:
        shutil.copy(path, copies / path.name)
    pool = _ShuffledPool()
    pooled = plots.write_plots(out, runs, coverage, reader, pool=pool)
    assert pool.tasks == 2 and pooled == here and len(here) == 8
    for path in pooled:
        assert path.read_bytes() == (copies / path.name).read_bytes(), path.name
