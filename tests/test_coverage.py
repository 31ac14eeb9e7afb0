"""The coverage metric against shapely and against its dense twin."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from navbench import World
from navbench.metrics import coverage
from navbench.metrics.coverage import PREFILL_TILES, RESOLUTION, CoverageGrid, capsule_rows, coverable_area, coverable_region, _robot_sums, _still
from navbench.world.epuck import BODY_RADIUS
from navbench.world.geometry import arena_walls
from navbench.world.raycast import point_segment_distance
from navbench.world.scenarios import scenario

R = BODY_RADIUS
ROOM = World(walls=[arena_walls(3.0, 3.0)], start=(1.5, 1.5, 0.0))


def _drive(grid, points):
    """Feed ``points`` (T, 2) to a one-robot grid as consecutive poses, as the episode loop does."""
    grid.update(points[:1], points[:1])
    for p, q in zip(points[:-1], points[1:]):
        grid.update(p[None], q[None])


def _straight(start, angle, length, step=0.02):
    n = max(1, int(np.ceil(length / step)))
    return start + np.outer(np.linspace(0.0, length, n + 1), [np.cos(angle), np.sin(angle)])


def _arc(centre, radius, a0, sweep, step=0.01):
    n = max(1, int(np.ceil(abs(sweep) * radius / step)))
    t = a0 + np.linspace(0.0, sweep, n + 1)
    return centre + radius * np.column_stack([np.cos(t), np.sin(t)])


def _true_area(points):
    return LineString(points).buffer(R, quad_segs=256).area


def test_coverable_area_is_counted_on_the_samples_and_matches_the_exact_area():
    world = scenario("empty_room")
    side = 5.0 - 2 * 0.02  # the body centre keeps r + standoff; the disc reaches standoff from the walls
    assert coverable_area(world) == pytest.approx(side**2 - (4 - np.pi) * R**2, rel=1e-4)
    assert coverable_area(world) == pytest.approx(coverable_region(world).area, rel=1e-4)
    grid = CoverageGrid([world])
    assert grid.total[0] * RESOLUTION**2 == coverable_area(world)


@settings(max_examples=30, deadline=None)
@given(x=st.floats(1.5, 1.51), y=st.floats(1.5, 1.51), angle=st.floats(0.0, 2 * np.pi), length=st.floats(0.5, 1.2))
def test_a_straight_drive_is_counted_within_2_percent_of_shapely(x, y, angle, length):
    grid = CoverageGrid([ROOM])
    points = _straight(np.array([x, y]), angle, length)
    _drive(grid, points)
    assert grid.covered_area[0] == pytest.approx(_true_area(points), rel=0.02)


@pytest.mark.parametrize("angle", [0.0, np.pi / 2, 0.3, np.pi / 4])
def test_straight_drives_average_within_1_percent_over_offsets(angle):
    """Lanes along the sample rows are the worst case of a single drive; over offsets the count is unbiased."""
    errors = []
    for offset in np.linspace(0.0, RESOLUTION, 9, endpoint=False):
        points = _straight(np.array([1.0, 1.0]) + offset * np.array([-np.sin(angle), np.cos(angle)]), angle, 0.6)
        grid = CoverageGrid([ROOM])
        _drive(grid, points)
        errors.append(grid.covered_area[0] / _true_area(points) - 1)
    assert abs(np.mean(errors)) < 0.01
    assert np.max(np.abs(errors)) < 0.02
    assert np.ptp(errors) > 0 or angle not in (0.0, np.pi / 2)  # the rows do quantise an aligned lane


@settings(max_examples=20, deadline=None)
@given(radius=st.floats(0.05, 0.6), a0=st.floats(0.0, 2 * np.pi), sweep=st.floats(1.0, 6.0),
       side=st.sampled_from([-1.0, 1.0]))
def test_an_arc_is_counted_within_2_percent_of_shapely(radius, a0, sweep, side):
    points = _arc(np.array([1.5, 1.5]), radius, a0, side * sweep)
    grid = CoverageGrid([ROOM])
    _drive(grid, points)
    assert grid.covered_area[0] == pytest.approx(_true_area(points), rel=0.02)


def test_capsule_rows_are_where_the_rows_cross_the_capsule():
    """Against point-segment distances along each row: moves of every direction, axis-aligned and
    zero-length ones included."""
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 0.2, (100, 2))
    b = a + rng.normal(0, 0.05, (100, 2))
    b[:20] = a[:20]
    b[20:40, 1] = a[20:40, 1]
    b[40:60, 0] = a[40:60, 0]
    y = rng.uniform(-0.1, 0.3, (100, 20))
    lo, hi = capsule_rows(y - a[:, 1:2], b[:, :1] - a[:, :1], b[:, 1:2] - a[:, 1:2], R)
    xs = np.linspace(-0.2, 0.4, 6001)
    for k in range(100):
        for w in range(20):
            inside = xs[point_segment_distance(xs, np.full_like(xs, y[k, w]), *a[k], *b[k]) <= R]
            if len(inside) == 0:
                assert not lo[k, w] <= hi[k, w]
            else:
                assert abs(inside.min() - (a[k, 0] + lo[k, w])) < 1.1e-4
                assert abs(inside.max() - (a[k, 0] + hi[k, w])) < 1.1e-4


def _dense_twin(grid, b, moves):
    """The simple twin of CoverageGrid: every coverable sample of world ``b`` within R of any move (m)."""
    coverable, _ = grid.world_grid(b)
    ny, nx = coverable.shape
    x0, y0 = grid.origins[b]
    cx, cy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * grid.res, y0 + (np.arange(ny) + 0.5) * grid.res)
    covered = np.zeros_like(coverable)
    for (ax, ay), (bx, by) in moves:
        box = np.s_[max(int((min(ay, by) - R - y0) / grid.res), 0):max(int((max(ay, by) + R - y0) / grid.res) + 2, 0),
                    max(int((min(ax, bx) - R - x0) / grid.res), 0):max(int((max(ax, bx) + R - x0) / grid.res) + 2, 0)]
        covered[box] |= point_segment_distance(cx[box], cy[box], ax, ay, bx, by) <= grid.radius
    return coverable & covered


@pytest.mark.parametrize("batch,active_share,jump", [(1, 1.0, 0.004), (1, 1.0, 0.3), (3, 1.0, 0.01), (3, 0.5, 0.01),
                                                    (3, 0.5, 0.3)])
def test_coverage_grid_marks_exactly_the_samples_its_dense_twin_marks(batch, active_share, jump):
    """Small steps (runs within one word), and jumps wider than the grids; robots leave the grid too."""
    worlds = [World(walls=[arena_walls(0.25 + 0.3 * k, 0.25 + 0.2 * k)], start=(0.12, 0.12, 0.0))
              for k in range(batch)]
    grid = CoverageGrid(worlds, standoff=0.0)
    rng = np.random.default_rng(batch * 10 + int(jump * 10) + int(active_share * 2))
    pos = np.array([[0.12, 0.12]] * batch)
    grid.update(pos, pos)
    moves = [[(p, p)] for p in pos]
    for _ in range(100):
        new = pos + rng.normal(0, jump, size=pos.shape)
        new = np.clip(new, -0.06, [[w.bounds[2] + 0.01, w.bounds[3] + 0.01] for w in worlds])  # edges too
        active = rng.random(batch) < active_share
        grid.update(pos, new, active)
        for b in np.flatnonzero(active):
            moves[b].append((pos[b], new[b]))
        pos = np.where(active[:, None], new, pos)
    for b in range(batch):
        expected = _dense_twin(grid, b, moves[b])
        coverable, covered = grid.world_grid(b)
        assert np.array_equal(covered, expected)
        assert grid.count[b] == expected.sum() > 0
        assert jump > 0.1 or expected.sum() < coverable.sum()  # small steps leave samples uncovered


def test_a_nan_move_marks_nothing_alone_or_in_a_batch():
    """A diverged robot's run is reported as such later; its coverage update must not raise first."""
    grid = CoverageGrid([scenario("empty_room")] * 2)
    grid.update(np.array([[1.0, 1.0]] * 2), np.array([[1.0, 1.0]] * 2), np.array([False, True]))
    for active in ([True, False], [True, True]):
        grid.update(np.array([[np.nan, 1.0], [1.0, 1.0]]), np.array([[1.0, 1.0], [1.0, 1.01]]), np.array(active))
    assert grid.count[0] == 0 and grid.count[1] > 0


def test_coverage_never_exceeds_one_even_where_the_body_leaves_the_coverable_area():
    """The body sweeps the walls' stand-off band and beyond; only coverable samples count."""
    world = World(walls=[arena_walls(0.4, 0.3)], obstacles=[shapely.box(0.15, 0.1, 0.2, 0.15)],
                  start=(0.05, 0.05, 0.0))
    grid = CoverageGrid([world])
    rng = np.random.default_rng(2)
    _drive(grid, rng.uniform(-0.05, 0.45, (250, 2)))
    assert grid.fraction[0] == 1.0
    assert grid.count[0] == grid.total[0]


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), step=st.floats(0.0005, 0.05), turn=st.floats(0.0, 1.5))
def test_redundancy_is_never_negative(seed, step, turn):
    """Random walks of any step length and turn rate, reversals and spins in place included."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, turn, 120))
    steps = step * rng.choice([1.0, 1.0, 0.0, -1.0], 120)[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    grid = CoverageGrid([ROOM])
    _drive(grid, np.array([1.5, 1.5]) + np.cumsum(steps, axis=0))
    assert grid.redundancy[0] >= 0.0


def test_redundancy_counts_repeated_passes():
    there = _straight(np.array([1.0, 1.2]), 0.4, 1.0)
    grid = CoverageGrid([ROOM])
    _drive(grid, there)
    assert grid.redundancy[0] == pytest.approx(0.0, abs=1e-3)  # one pass: nothing swept twice
    _drive_on(grid, there[::-1])
    swath = 2 * R * 1.0
    assert grid.redundancy[0] == pytest.approx(swath / (swath + np.pi * R**2), rel=0.02)  # back: the lane again


def _drive_on(grid, points):
    for p, q in zip(points[:-1], points[1:]):
        grid.update(p[None], q[None])


def test_a_100_m_room_allocates_only_the_tiles_it_visits():
    world = World(walls=[arena_walls(100.0, 100.0)], start=(50.0, 50.0, 0.0))
    grid = CoverageGrid([world])
    _drive(grid, _straight(np.array([50.0, 50.0]), 0.2, 1.0))
    assert grid.pool.nbytes < 2**20  # a handful of 8 kB tiles, not the room's 800 MB
    assert grid.covered_area[0] == pytest.approx(2 * R + np.pi * R**2, rel=0.02)
    assert grid.total[0] * RESOLUTION**2 == pytest.approx(99.96**2, rel=1e-4)


def test_tiles_hold_exactly_the_coverable_runs_of_their_rows():
    """The tile fill against the runs rasterised densely: up to 6 runs a row, across tile columns and rows,
    touching (two runs sharing a sample, where an edge meets a row at a sample centre) or not."""
    grid = CoverageGrid([World(walls=[arena_walls(0.7, 0.45)], start=(0.35, 0.2, 0.0))], standoff=0.0)
    ny, nx = grid.shapes[0].tolist()
    rng = np.random.default_rng(1000)
    rows, first, last = [], [], []
    for j in range(ny):
        ends = np.sort(rng.integers(0, nx, 2 * int(rng.integers(0, 7))))
        touch = rng.random(len(ends) // 2) < 0.3
        for i in range(1, len(ends) // 2):
            if touch[i]:
                ends[2 * i] = ends[2 * i - 1]
        rows += [j] * (len(ends) // 2)
        first += ends[0::2].tolist()
        last += ends[1::2].tolist()
    grid.spans[0] = tuple(np.array(v, dtype=np.int64) for v in (rows, first, last))
    grid._row_starts[0] = np.searchsorted(grid.spans[0][0], np.arange(ny + 1))
    pools = []
    for fill in (lambda: grid._allocate(np.arange(len(grid._tile_of))), lambda: grid._fill_worlds(np.array([0]))):
        grid._tile_of[:], grid._pool_used = -1, 0  # lazily (tiles as first reached) or at set-up (small worlds)
        fill()
        coverable, covered = grid.world_grid(0)
        assert (np.diff(rows) == 0).sum() > ny and coverable.sum() > 0.2 * ny * nx
        assert not covered.any()  # every coverable sample's bit is set
        assert np.bitwise_count(grid.pool[:grid._pool_used]).sum() == coverable.sum()  # and no other
        pools.append(grid.pool[grid._tile_of].copy())
    assert np.array_equal(*pools)


def test_small_worlds_tiles_are_filled_at_set_up_large_ones_lazily():
    small = World(walls=[arena_walls(5.0, 5.0)], start=(2.5, 2.5, 0.0))
    large = World(walls=[arena_walls(8.0, 8.0)], start=(4.0, 4.0, 0.0))
    grid = CoverageGrid([small, large])
    tiles = grid._tile_counts()
    assert tiles[0] <= PREFILL_TILES < tiles[1]
    assert (grid._tile_of[:tiles[0]] >= 0).all() and (grid._tile_of[tiles[0]:] < 0).all()
    assert np.bitwise_count(grid.pool[:grid._pool_used]).sum() == grid.total[0]


def test_set_up_fill_is_only_for_runs_long_enough_to_repay_it():
    """Short runs (under PREFILL_AFTER_S) fill tiles as the robot reaches them; both ways mark the same."""
    from navbench import episode
    from navbench.metrics.coverage import PREFILL_AFTER_S

    small = World(walls=[arena_walls(5.0, 5.0)], start=(2.5, 2.5, 0.0))
    lazy = CoverageGrid([small, small], duration=[PREFILL_AFTER_S - 0.032, PREFILL_AFTER_S])
    assert (lazy._tile_of[:lazy._tile_counts()[0]] < 0).all() and (lazy._tile_of[lazy._tile_counts()[0]:] >= 0).all()
    path = np.array([[2.5, 2.5], [2.6, 2.5], [2.6, 2.7], [2.45, 2.6]])
    lazy.update_steps(np.repeat(path[:, None], 2, axis=1))
    assert lazy.count[0] == lazy.count[1] and lazy.swept[0] == lazy.swept[1]
    lazy.replace([1], [small], duration=1.0)
    assert (lazy._tile_of[lazy._tile_counts()[0]:] < 0).all()
    runs = [episode.Episode("random", small, seed=1, duration=d, task="coverage") for d in (0.064, PREFILL_AFTER_S)]
    grid = episode._BatchCoverage([(run, None, None, "coverage") for run in runs], np.array([small.start] * 2)).grid
    tiles = grid._tile_counts()[0]
    assert (grid._tile_of[:tiles] >= 0).sum() < tiles and (grid._tile_of[tiles:] >= 0).all()  # the loop passes durations


def test_a_world_without_coverable_samples_has_nan_coverage():
    world = World(walls=[arena_walls(0.05, 0.05)], start=(0.025, 0.025, 0.0))
    grid = CoverageGrid([world])
    grid.update(np.array([[0.025, 0.025]]), np.array([[0.025, 0.025]]))
    assert grid.total[0] == 0 and np.isnan(grid.fraction[0]) and np.isnan(grid.redundancy[0])


def test_the_disc_is_not_recounted_when_the_robot_spins_in_place():
    grid = CoverageGrid([ROOM])
    p = np.array([[1.5, 1.5]])
    for _ in range(5):
        grid.update(p, p)
    assert grid.covered_area[0] == pytest.approx(Point(1.5, 1.5).buffer(R, quad_segs=256).area, rel=0.01)
    assert grid.redundancy[0] == 0.0


def _stopping_controller():
    """A controller that drives straight and is done after 100 control steps."""
    from navbench.algorithms.base import Controller, no_failure
    from navbench.algorithms.common import both

    class StopsAfter(Controller):
        name = "stops_after_test"
        task = "coverage"
        reports_done = True

        def reset(self, obs, rng):
            super().reset(obs, rng)
            self.done = np.zeros(len(obs["pose"]), dtype=bool)

        def act(self, obs):
            self.done = self.done | (obs["step"] >= 100)
            return both(4.0, 4.0, len(obs["pose"])), no_failure(obs)

    return StopsAfter


def test_a_coverage_run_ends_when_its_controller_is_done_and_its_coverage_is_carried():
    from navbench.algorithms import registry
    from navbench.episode import Episode, run_episodes

    registry.register(_stopping_controller())
    world = scenario("empty_room")
    alone = run_episodes([Episode("stops_after_test", world, duration=20.0)])[0]
    pair = run_episodes([Episode("stops_after_test", world, duration=20.0), Episode("constant", world, duration=20.0)])
    m = alone.metrics
    assert m["done"] is True and m["done_time_s"] == pytest.approx(100 * 0.032)
    assert m["sim_time_s"] == pytest.approx(101 * 0.032)  # the step it asked for is taken, then it stops
    assert alone.coverage_curve[-1, 0] == 20.0 and alone.coverage_curve[-1, 1] == m["coverage"]
    np.testing.assert_equal({**pair[0].metrics, "episode_wall_s": 0}, {**m, "episode_wall_s": 0})  # batch-mates: none
    assert pair[1].metrics["done"] is False and pair[1].metrics["sim_time_s"] == pytest.approx(20.0)


def test_a_block_of_moves_marks_and_counts_what_its_steps_do_one_by_one():
    """update_steps against update: the same samples, swept counts and per-step new samples, for blocks
    of robots that start fresh, move in subsets, and diverge (a NaN move marks nothing)."""
    worlds = [World(walls=[arena_walls(0.5 + 0.2 * k, 0.4)], start=(0.2, 0.2, 0.0)) for k in range(3)]
    rng = np.random.default_rng(7)
    path = np.array([0.2, 0.2]) + np.cumsum(rng.normal(0, 0.006, (60, 3, 2)), axis=0)
    path[37:, 2] = np.nan
    path[20, 1, 0] += 0.2  # a jump
    blocked, stepped = CoverageGrid(worlds, standoff=0.0), CoverageGrid(worlds, standoff=0.0)
    active = np.array([True, True, False])
    for start, stop, who in ((0, 1, None), (1, 9, None), (9, 30, active), (30, 45, None), (45, 59, active)):
        new = blocked.update_steps(path[start:stop + 1], who)
        for s in range(start, stop):
            before = stepped.count.copy()
            stepped.update(path[s], path[s + 1], who)
            assert np.array_equal(new[s - start], stepped.count - before)
    assert np.array_equal(blocked.count, stepped.count) and np.array_equal(blocked.swept, stepped.swept)
    assert blocked.count.min() > 0
    for b in range(3):
        assert np.array_equal(blocked.world_grid(b)[1], stepped.world_grid(b)[1])


def _row_twin(grid, b, moves):
    """The sample-level twin of the kernel for world ``b``: per move (m) the samples of each row between
    ``capsule_rows``' ends, less the run of the disc at the move's start (none at the first), marked in a
    dense grid row by row; returns (covered (ny, nx) bool, each move's new samples, swept samples)."""
    coverable, _ = grid.world_grid(b)
    ny, nx = coverable.shape
    r = grid.radius / grid.res
    covered, new, swept = np.zeros_like(coverable), [], 0
    for m, (p0, p1) in enumerate(moves):
        (ax, ay), (bx, by) = (np.asarray(p0) - grid.origins[b]) / grid.res - 0.5, (np.asarray(p1) - grid.origins[b]) / grid.res - 0.5
        rows = np.arange(max(np.ceil(min(ay, by) - r), 0.0), min(np.floor(max(ay, by) + r), ny - 1) + 1)
        e = rows - ay
        lo, hi = capsule_rows(e, np.array(bx - ax), np.array(by - ay), r)
        half = np.sqrt(np.maximum(r * r - e * e, 0.0))
        count = 0
        for j, e_j, lo_j, hi_j, h in zip(rows.astype(int), e, lo, hi, half):
            run = np.zeros(nx, dtype=bool)
            run[max(int(np.ceil(lo_j + ax)), 0):int(min(np.floor(hi_j + ax), nx - 1)) + 1] = lo_j <= hi_j
            if m > 0 and r * r - e_j * e_j >= 0.0:
                run[max(int(np.ceil(ax - h)), 0):max(int(np.floor(ax + h)) + 1, 0)] = False
            swept += int(run.sum())
            count += int((run & coverable[j] & ~covered[j]).sum())
            covered[j] |= run & coverable[j]
        new.append(count)
    return covered, new, swept


def _whole_columns(x, origin, res):
    """``x`` (m) moved to the nearest positions whose sample column (x - origin) / res - 0.5 is a whole number."""
    out, origin = x.copy(), np.broadcast_to(origin, x.shape)
    for i, v in np.ndenumerate(x):
        for k in (0, 1, -1, 2, -2, 3, -3):
            c = origin[i] + (np.round((v - origin[i]) / res - 0.5) + k + 0.5) * res
            if (c - origin[i]) / res - 0.5 == np.floor((c - origin[i]) / res - 0.5):
                out[i] = c
                break
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_blocks_of_moves_mark_and_count_exactly_the_samples_of_the_row_twin(seed):
    """Pins the kernel's samples, per-move counts and swept counts to ``capsule_rows`` row by row: steps of
    the loop's size, spins, moves along the rows and columns, long moves, robots at and past the grids'
    edges, fresh robots, subsets of robots moving, blocks of 1-7 moves; seed 2 with poses on whole sample
    columns too (where the kernel must move the disc off the rows it misses)."""
    rng = np.random.default_rng(1000 + seed)
    worlds = [World(walls=[arena_walls(0.3 + 0.1 * k, 0.25)], start=(0.1, 0.1, 0.0)) for k in range(3)]
    grid = CoverageGrid(worlds, standoff=0.0)
    pos = np.full((3, 2), 0.1)
    moves, counts = [[] for _ in range(3)], [[] for _ in range(3)]
    for _ in range(40):
        size, who = int(rng.integers(1, 8)), rng.random(3) < 0.7
        steps = rng.normal(0, 0.0032, (size, 3, 2)) * rng.choice([0.0, 1.0, 1.0, 30.0], (size, 3, 1))
        steps[rng.random((size, 3)) < 0.2, 1] = 0.0  # along a row
        steps[rng.random((size, 3)) < 0.1, 0] = 0.0  # along a column
        block = np.clip(pos + np.concatenate([np.zeros((1, 3, 2)), np.cumsum(steps, axis=0)]), -0.05, 0.45)
        if seed == 2:
            whole = np.flatnonzero(rng.random(3) < 0.5)
            block[1:, whole, 0] = _whole_columns(block[1:, whole, 0], grid.origins[whole, 0], grid.res)
        new = grid.update_steps(block, who)
        for b in np.flatnonzero(who):
            moves[b] += list(zip(block[:-1, b], block[1:, b]))
            counts[b] += new[:, b].tolist()
        pos = np.where(who[:, None], block[-1], pos)
    for b in range(3):
        covered, new, swept = _row_twin(grid, b, moves[b])
        assert np.array_equal(grid.world_grid(b)[1], covered)
        assert counts[b] == new and grid.count[b] == sum(new) and grid.swept[b] == swept
        assert 0 < grid.count[b] < grid.total[b]


def test_the_episode_loop_counts_coverage_in_blocks_as_step_by_step(monkeypatch):
    """Thresholds, curves and metrics of runs that end at different steps, sampled at different rates,
    with the loop's blocks and with one step at a time."""
    from navbench import episode
    from navbench.episode import Episode, run_episodes

    room = World(walls=[arena_walls(0.3, 0.3)], start=(0.15, 0.15, 0.0))
    runs = [Episode(name, room, seed=1, duration=d, trajectory_hz=hz, task="coverage")
            for name, d, hz in (("spiral", 6.0, 10.0), ("random", 5.0, 31.25), ("zigzag", 6.0, 1.0))]
    blocks = run_episodes(runs)
    monkeypatch.setattr(episode, "coverage_block", lambda batch: 1)
    steps = run_episodes(runs)
    for a, b in zip(blocks, steps):
        np.testing.assert_equal({**a.metrics, "episode_wall_s": 0}, {**b.metrics, "episode_wall_s": 0})
        np.testing.assert_array_equal(a.coverage_curve, b.coverage_curve)
    assert all(r.metrics["t_cov_30"] > 0 for r in blocks)  # thresholds are crossed inside blocks


def test_only_coverage_runs_get_a_grid_and_each_row_is_the_same_alone_and_beside_other_tasks(monkeypatch):
    """The loop builds a grid of the coverage runs' worlds only (none for a batch without one); a goal
    or none run measures no coverage (NaN metrics, an empty series); a coverage run's row and a goal
    run's row are the same alone as beside runs of the other task."""
    from navbench import episode
    from navbench.episode import Episode, run_bytes, run_episodes
    from navbench.metrics import COVERAGE_METRICS

    built = []
    monkeypatch.setattr(episode, "CoverageGrid", lambda worlds, **kw: built.append(len(worlds)) or CoverageGrid(worlds, **kw))
    world = World(walls=[arena_walls(1.0, 1.0)], start=(0.3, 0.5, 0.0), goal=(0.6, 0.5))
    goal, cover = Episode("constant", world, task="goal", duration=3.0), Episode("spiral", world, task="coverage", duration=3.0)
    none = Episode("constant", world, task="none", duration=2.0)
    mixed = run_episodes([goal, cover, none, goal])
    assert built == [1]
    alone = [run_episodes([ep])[0] for ep in (goal, cover, none)]
    assert built == [1, 1]  # the goal and none runs alone: no grid
    same = lambda a, b: np.testing.assert_equal({**a.metrics, "episode_wall_s": 0}, {**b.metrics, "episode_wall_s": 0})
    for a, b in zip(alone + [alone[0]], mixed):
        same(a, b)
        np.testing.assert_array_equal(a.coverage_curve, b.coverage_curve)
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
    for r in (mixed[0], mixed[2]):
        assert all(np.isnan(r.metrics[k]) for k in COVERAGE_METRICS) and r.coverage_curve.shape == (0, 2)
    assert mixed[0].metrics["success"] is True and mixed[1].metrics["coverage"] > 0.01
    assert mixed[1].coverage_curve.shape == (31, 2) and mixed[1].coverage_curve[-1, 1] == mixed[1].metrics["coverage"]
    assert run_bytes(world, 600.0, coverage=False) < run_bytes(world, 600.0)  # no tiles charged


def _full_rows(monkeypatch, a, r, shape, fresh=None):
    """(lengths (N, R), bounds (K + 1,)) of :func:`coverage._crescents` for robots standing at ``a``
    (N, K, 2) with no robot skipped as still."""
    monkeypatch.setattr(coverage, "_still", lambda x, dx, dy, fresh: np.zeros(len(x), dtype=bool))
    _, bounds, _, lengths, _ = coverage._crescents(a, a.copy(), shape, r, fresh)
    monkeypatch.undo()
    return lengths, bounds


def test_robots_standing_still_add_nothing_except_on_a_whole_sample_column(monkeypatch):
    """``_still`` robots (every move still, not fresh, x not a whole column) get no rows: the rows they
    would get hold no sample, for random radii and positions (rows at the disc's edge, off the grid
    too). At a whole column the capsule test can keep a row the disc misses (r = 30.32..., y = 62.32...:
    row 32 is 30.32... plus one ulp below): one sample, so such robots are computed."""
    rng = np.random.default_rng(1002)
    for _ in range(50):
        n, k, r = int(rng.integers(1, 7)), 64, 20.0 + 20.0 * rng.random()
        y = rng.integers(-40, 400, k) + np.where(rng.random(k) < 0.5, r, -r)  # rows at the disc's edge
        y += rng.integers(-3, 4, k) * np.spacing(y) + rng.choice([0.0, 0.0, 0.3], k)
        x = rng.integers(-40, 400, k) + rng.choice([0.5, 0.25, 1e-9, 1.0 - 2.0**-40], k)
        a = np.broadcast_to(np.stack([x, y], axis=-1), (n, k, 2)).copy()
        shape = np.broadcast_to([300.0, 300.0], (k, 2))
        lengths, _ = _full_rows(monkeypatch, a, r, shape)
        assert lengths.sum() == 0
        assert _still(x, np.zeros((n, k)), np.zeros((n, k)), None).all()
        assert not _still(x, np.zeros((n, k)), np.zeros((n, k)), np.ones(k, dtype=bool)).any()  # fresh: its disc
    r, y = 30.321371710957575, 62.32137171095758
    for x, samples in ((100.0, 1), (100.5, 0)):
        a = np.array([[[x, y]]])
        lengths, _ = _full_rows(monkeypatch, a, r, np.array([[300.0, 300.0]]))
        assert lengths.sum() == samples
        assert _still(np.array([x]), np.zeros((1, 1)), np.zeros((1, 1)), None)[0] == (samples == 0)
    moving = np.zeros((3, 2))
    moving[2, 1] = 1e-12
    assert not _still(np.array([0.5, 0.5]), moving, np.zeros((3, 2)), None)[1]


def test_the_kernels_per_robot_counts_are_each_robots_bits_robots_without_words_included():
    rng = np.random.default_rng(1001)
    for _ in range(100):
        n, k = int(rng.integers(1, 6)), int(rng.integers(1, 9))
        words = rng.integers(0, 4, k) * rng.choice([0, 1], k)  # some robots without words, first and last too
        bounds = np.concatenate([[0], np.cumsum(words)])
        masks = rng.integers(0, 2**63, (n, int(bounds[-1])), dtype=np.uint64) * rng.choice([0, 1], (n, 1)).astype(np.uint64)
        bits = np.array([[sum(bin(int(v)).count("1") for v in masks[s, bounds[i]:bounds[i + 1]]) for i in range(k)]
                         for s in range(n)]).reshape(n, k)
        assert np.array_equal(_robot_sums(masks, bounds), bits)
