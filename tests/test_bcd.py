"""``bcd``: the boustrophedon cells, the plan they give, and a run that ends when the plan is done."""

import itertools

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from navbench import World, random_world
from navbench.algorithms import bcd
from navbench.algorithms.bcd import (BCDParams, _slice_spans, _x_monotone, coverage_path, decompose, free_space,
                                     merge_cells, order_tours, tour_cost)
from navbench.episode import Episode, run_episode
from navbench.metrics.coverage import coverable_region
from navbench.world.epuck import BODY_RADIUS
from navbench.world.geometry import arena_walls


@pytest.fixture(scope="module")
def room():
    return random_world(1000, size=(3.0, 3.0), clutter=0.1)


def test_the_cells_partition_the_free_space_into_x_monotone_pieces(room):
    space = free_space(room, BODY_RADIUS + 0.01)
    cells = decompose(space)
    merged = merge_cells(cells)
    assert len(cells) > 5  # the obstacles split the slices
    assert len(merged) < len(cells)
    for pieces in (cells, merged):
        assert sum(c.area for c in pieces) == pytest.approx(space.area, abs=1e-5)  # slivers of the cuts aside
        assert shapely.union_all(pieces).symmetric_difference(space).area < 1e-5
        for cell in pieces:
            assert not cell.interiors
            x0, _, x1, _ = cell.bounds
            for x in np.linspace(x0, x1, 9)[1:-1]:  # every slice of a cell is one interval
                slice_ = LineString([(x, -1.0), (x, 10.0)]).intersection(cell)
                assert len([g for g in shapely.get_parts(slice_) if g.length > 1e-9]) == 1


def test_lane_ends_are_where_the_slices_meet_the_cell_boundary(room):
    space = free_space(room, BODY_RADIUS + 0.01)
    for cell in merge_cells(decompose(space)):
        assert _x_monotone(cell)
        x0, y0, x1, y1 = cell.bounds
        xs = np.linspace(x0, x1, 7)[1:-1]
        lo, hi = _slice_spans(cell.exterior, xs)
        for x, a, b in zip(xs, lo, hi):  # the slow twin: shapely's intersection
            ys = shapely.get_coordinates(LineString([(x, y0 - 1.0), (x, y1 + 1.0)]).intersection(cell))[:, 1]
            assert (a, b) == pytest.approx((ys.min(), ys.max()), abs=1e-9)


def test_the_plan_keeps_its_margin_and_sweeps_the_coverable_region(room):
    p = BCDParams()
    path = coverage_path(room, np.array(room.start[:2]), p)
    line = LineString(path)
    assert line.distance(room.solid) > BODY_RADIUS + p.margin - 5e-4  # arcs polygonised: 0.3 mm
    region = coverable_region(room)
    missed = region.difference(line.buffer(BODY_RADIUS, quad_segs=16)).area / region.area
    assert missed < 0.01
    spacing = 2 * BODY_RADIUS - p.overlap
    assert line.length < 1.3 * region.area / spacing  # near the lanes alone (measured 1.22: joins, passes, transitions)


def test_a_small_room_is_covered_and_the_run_ends_at_done():
    world = World(walls=(arena_walls(0.8, 0.6),), start=(0.2, 0.3, 1.0), name="small_room")
    r = run_episode(Episode("bcd", world, duration=600.0, task="coverage", seed=1001)).metrics
    assert r["done"] and r["done_time_s"] < 120.0
    assert r["sim_time_s"] == pytest.approx(r["done_time_s"], abs=0.05)
    assert r["coverage"] > 0.98
    assert r["collisions"] == 0


def _segments(seed, n):
    """n random segments in a 3 m square as tasks that can be driven either way, with their cost matrix."""
    ends = np.random.default_rng(seed).uniform(0.0, 3.0, (n, 2, 2))
    points = np.vstack([[[1.5, 1.5]], ends.reshape(-1, 2)])  # point 0: the start
    cost = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
    entry = 1 + np.array([[2 * t, 2 * t + 1] for t in range(n)])
    exit_ = entry[:, ::-1].copy()
    length = np.repeat(np.hypot(*(ends[:, 1] - ends[:, 0]).T)[:, None], 2, axis=1)
    return cost, entry, exit_, length, np.array([[1, 0]] * n)


def _optimum(cost, entry, exit_, length):
    """The shortest tour by brute force: every order, every direction."""
    n = len(entry)
    flips = np.array(list(itertools.product((0, 1), repeat=n)))  # (2**n, n)
    best = np.inf
    for order in itertools.permutations(range(n)):
        rows = np.array(order)[:, None]
        e, x = entry[rows, flips.T].T, exit_[rows, flips.T].T  # (2**n, n)
        total = cost[0, e[:, 0]] + cost[x[:, :-1], e[:, 1:]].sum(axis=1) + length[list(order), 0].sum()
        best = min(best, total.min())
    return best


def test_the_task_order_is_near_the_optimum_and_beats_the_greedy_one(monkeypatch):
    gaps, greedy_gaps = [], []
    for seed in range(1000, 1005):
        cost, entry, exit_, length, reverse = _segments(seed, 6)
        best = _optimum(cost, entry, exit_, length)
        seq, cfg = order_tours(0, cost, entry, exit_, length, reverse)
        assert sorted(seq) == list(range(6))
        gaps.append(tour_cost(0, cost, entry, exit_, length, seq, cfg) / best - 1.0)
        with monkeypatch.context() as m:
            m.setattr(bcd, "MAX_PASSES", 0)  # the greedy start alone
            seq, cfg = order_tours(0, cost, entry, exit_, length, reverse)
        greedy_gaps.append(tour_cost(0, cost, entry, exit_, length, seq, cfg) / best - 1.0)
    assert max(gaps) < 0.02
    assert max(greedy_gaps) > 0.05  # the instances are ones where the greedy order alone is poor


def test_a_ring_cut_once_gives_shapelys_substrings_bit_for_bit():
    import shapely.ops

    ring = free_space(random_world(1300, size=(2.0, 2.0), clutter=0.1), BODY_RADIUS + 0.01).exterior
    cut = bcd.RingLine(ring)
    rng = np.random.default_rng(0)
    vertex_at = shapely.line_locate_point(cut.line, shapely.points(cut.vertices[::7]))
    ends = np.r_[0.0, cut.length, vertex_at, rng.uniform(0.0, cut.length, 40)]
    for start, end in itertools.product(ends[::3], ends[1::3]):
        twin = shapely.get_coordinates(shapely.ops.substring(cut.line, start, end))
        assert np.array_equal(cut.substring(start, end), twin), (start, end)
