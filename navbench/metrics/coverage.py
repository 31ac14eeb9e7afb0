"""Area coverage on a fine bit-packed sample grid, batched over worlds.

Each world is sampled at the points (x0 + (i + 1/2) h, y0 + (j + 1/2) h),
``h`` = :data:`RESOLUTION` (1.25 mm), one bit per sample, 64 samples to a
word. A move from p0 to p1 sweeps a capsule of the body's radius; its
intersection with each sample row is an exact interval (the capsule is
convex), so a step marks whole runs of bits per row instead of testing
samples one by one. The covered area is ``h**2`` times the covered samples:
a straight drive of 0.5 m or more at any offset and angle, and an arc, is
within 2 % of shapely's ``buffer(r)`` of its path (a lane along the rows
counts 59 or 60 rows of its 59.2), within 1 % averaged over offsets (the
sample count is unbiased); see ``docs/metrics.md`` for the measurements
behind the choice of method.

The denominator, the coverable area, is counted on the same samples: those
inside what the body can sweep from the start while keeping ``standoff``
from every solid (the start's component of free space eroded by body radius
+ standoff, dilated by the body radius, exact with shapely, rasterised by an
exact scanline). Only coverable samples are marked, so coverage never
exceeds 1.

Memory: the grid is cut into tiles of 256 x 256 samples (8 kB). A world of
at most :data:`PREFILL_TILES` tiles (a 5 m x 5 m room: 2 MB) gets all of them
at set-up; a larger one allocates a tile when the body first reaches it, so a
100 m room costs what its visited tiles cost.

``redundancy`` is on the same footing: the sum of each step's swept samples
(the capsule's samples outside the body's disc at the step's start: what the
step adds to the body's footprint) over the covered samples, minus one.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box

from navbench.world.epuck import BODY_RADIUS

RESOLUTION = 0.00125  #: m, sample spacing of the coverage grid (8 samples per cm)
TILE_ROWS = 256  #: sample rows per tile
TILE_WORDS = 4  #: 64-bit words per tile row (256 samples)
#: a world of at most this many tiles (2 MB: 5.12 m x 5.12 m) gets all of them filled at set-up, in one
#: pass (cheaper than filling them a few at a time as the robot reaches them); larger worlds fill lazily
PREFILL_TILES = 256
#: s of simulated time from which filling at set-up pays: it costs about 10 ms a 5 m room and saves about
#: 2.3 us a robot-step at 64 worlds (docs/speed.md, 2026-12-18), so it is repaid after about 4,300 steps (138 s)
PREFILL_AFTER_S = 150.0
THRESHOLDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0)
#: the tasks whose runs measure coverage: only their worlds get a coverage grid (episode loop, gym);
#: a run of any other task measures none (its :data:`COVERAGE_METRICS` are NaN, its coverage series empty)
COVERAGE_TASKS = frozenset({"coverage"})
#: the result columns only runs of :data:`COVERAGE_TASKS` measure
COVERAGE_METRICS = ("coverage", "redundancy", "coverage_per_m") + tuple(f"t_cov_{int(round(t * 100))}" for t in THRESHOLDS)
_LOW = np.array([(1 << k) - 1 for k in range(65)], dtype=np.uint64)  # _LOW[k]: the k lowest bits set
_HIGH = ~_LOW  # _HIGH[k]: all but the k lowest bits
_EMPTY = float(2**40)  # the first column of an empty run, past every grid's columns (a multiple of 64)
_TILE = TILE_ROWS * TILE_WORDS  # words per tile


def coverable_region(world, standoff=0.02, radius=BODY_RADIUS):
    """The coverable area as a shapely geometry: the start's component of free space
    eroded by ``radius + standoff``, dilated by ``radius`` (exact, no grid).

    If the start itself is closer than ``radius + standoff`` to a solid, the
    nearest component is used; empty if nothing is coverable.
    """
    parts = eroded_parts(world, standoff, radius)
    if not len(parts):
        return Polygon()
    return parts[start_component(world, parts)].buffer(radius, quad_segs=16)


_PARTS = {}  # (geometry hash, standoff, radius) -> eroded free components; a map's world seeds share them
_PARTS_MAX = 8


def eroded_parts(world, standoff=0.02, radius=BODY_RADIUS):
    """(P,) shapely Polygons: the components of the free space within the bounds eroded by ``radius +
    standoff``; cached by the world's geometry (not its start) for the last few geometries."""
    key = (world.geometry_hash, float(standoff), float(radius))
    if key not in _PARTS:
        xmin, ymin, xmax, ymax = world.bounds
        free = box(xmin, ymin, xmax, ymax).difference(world.solid)
        eroded = free.buffer(-(radius + standoff), quad_segs=16)
        parts = [g for g in getattr(eroded, "geoms", [eroded]) if not g.is_empty]
        while len(_PARTS) >= _PARTS_MAX:
            _PARTS.pop(next(iter(_PARTS)))
        _PARTS[key] = np.array(parts, dtype=object)
    return _PARTS[key]


def start_component(world, parts):
    """Index into ``parts`` (:func:`eroded_parts`) of the component nearest the start (the first of equals)."""
    return int(np.argmin(shapely.distance(parts, Point(world.start[:2]))))


def grid_shape(bounds, resolution=RESOLUTION):
    """(rows, columns) of samples spanning ``bounds`` (xmin, ymin, xmax, ymax), m."""
    xmin, ymin, xmax, ymax = bounds
    return max(1, int(round((ymax - ymin) / resolution))), max(1, int(round((xmax - xmin) / resolution)))


def scanline_spans(geometry, origin, shape, resolution=RESOLUTION):
    """The samples inside a polygonal ``geometry`` as runs per row: (row, first, last) (S,) int64 each,
    sorted by row then column; sample (j, i) lies at ``origin + ((i, j) + 1/2) resolution``.

    Exact even-odd scanline over the rings' edges (half-open in y, so a vertex on a row counts once).
    """
    empty = np.zeros(0, np.int64)
    rings = [] if geometry.is_empty else shapely.get_rings(shapely.get_parts(geometry))
    if len(rings) == 0:
        return empty, empty, empty
    x0, y0 = origin
    ny, nx = shape
    starts, ends = [], []
    for ring in rings:
        xy = shapely.get_coordinates(ring)
        starts.append(xy[:-1])
        ends.append(xy[1:])
    p, q = np.concatenate(starts), np.concatenate(ends)
    lo, hi = np.minimum(p[:, 1], q[:, 1]), np.maximum(p[:, 1], q[:, 1])
    first = np.maximum(np.ceil((lo - y0) / resolution - 0.5), 0).astype(np.int64)  # rows with lo <= y < hi
    last = np.minimum(np.ceil((hi - y0) / resolution - 0.5) - 1, ny - 1).astype(np.int64)
    n = np.maximum(last - first + 1, 0)
    edge = np.repeat(np.arange(len(p)), n)
    rows = np.repeat(first, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    y = y0 + (rows + 0.5) * resolution
    (px, py), (qx, qy) = p[edge].T, q[edge].T
    x = px + (y - py) * (qx - px) / (qy - py)
    order = np.lexsort((x, rows))
    rows, x = rows[order].reshape(-1, 2), x[order].reshape(-1, 2)  # each row crosses an even number of times
    i_first = np.maximum(np.ceil((x[:, 0] - x0) / resolution - 0.5), 0).astype(np.int64)
    i_last = np.minimum(np.floor((x[:, 1] - x0) / resolution - 0.5), nx - 1).astype(np.int64)
    keep = i_first <= i_last
    return rows[keep, 0], i_first[keep], i_last[keep]


_SPANS = {}  # (geometry hash, component, standoff, resolution, radius) -> coverable spans; worlds repeat
_SPAN_CACHE_ROWS = 2_000_000  # spans kept (a 5 m room's take about 4,000; 48 bytes each)


def coverable_spans(world, standoff=0.02, resolution=RESOLUTION, radius=BODY_RADIUS):
    """(rows, first, last) (S,) int64: the coverable samples of ``world`` as runs per row
    (:func:`scanline_spans` of :func:`coverable_region`, origin the world's lower-left bound);
    cached for recently seen geometries and start components (a map's starts in one component share them)."""
    parts = eroded_parts(world, standoff, radius)
    component = start_component(world, parts) if len(parts) else -1
    key = (world.geometry_hash, component, float(standoff), float(resolution), float(radius))
    if key not in _SPANS:
        origin, shape = world.bounds[:2], grid_shape(world.bounds, resolution)
        spans = scanline_spans(coverable_region(world, standoff, radius), origin, shape, resolution)
        while _SPANS and sum(len(s[0]) for s in _SPANS.values()) + len(spans[0]) > _SPAN_CACHE_ROWS:
            _SPANS.pop(next(iter(_SPANS)))  # the oldest first
        _SPANS[key] = tuple(a.copy() for a in spans)
        for a in _SPANS[key]:
            a.flags.writeable = False
    return _SPANS[key]


def coverable_area(world, standoff=0.02, resolution=RESOLUTION, radius=BODY_RADIUS):
    """m^2: the coverage denominator, the coverable samples times ``resolution**2``."""
    _, first, last = coverable_spans(world, standoff, resolution, radius)
    return float((last - first + 1).sum()) * resolution**2


def capsule_rows(e, dx, dy, radius):
    """(lo, hi) (K, W): where rows ``e`` (K, W) above a segment's start cross its capsule of
    ``radius``, as offsets from the start (any length unit); lo > hi where a row misses it.

    ``dx``, ``dy`` (K, 1): the segment. The capsule is convex, so a row crosses it in one
    interval; its ends are the extremes over the segment's points s(t) of
    s_x -+ sqrt(r^2 - (e - s_y)^2), concave in t: maximised in closed form, clipped to the t whose
    disc reaches the row. The reference of the kernel (:func:`_crescents` repeats its float
    operations on whole arrays; the row twin in the tests pins the two together).
    """
    length = np.hypot(dx, dy)
    inv = 1.0 / np.where(dy == 0.0, 1e-300, dy)  # a horizontal move: t runs to +-inf, clipped below
    reach = np.abs(inv) * (radius * dx / np.where(length == 0.0, 1.0, length))  # r cos(heading) / |dy|
    ei = e * inv
    half_t = np.abs(radius * inv)
    t_lo, t_hi = np.maximum(ei - half_t, 0.0), np.minimum(ei + half_t, 1.0)
    r2 = radius * radius
    t = np.minimum(np.maximum(ei + reach, t_lo), t_hi)
    hi = t * dx + np.sqrt(np.maximum(r2 - (e - t * dy) ** 2, 0.0))
    t = np.minimum(np.maximum(ei - reach, t_lo), t_hi)
    lo = t * dx - np.sqrt(np.maximum(r2 - (e - t * dy) ** 2, 0.0))
    return np.where(t_lo <= t_hi, lo, np.inf), hi


class CoverageGrid:
    """Covered samples of B worlds (``standoff``: m, scalar or (B,)).

    ``duration`` (s, scalar or (B,)): how long each world's run lasts; a small world
    (:data:`PREFILL_TILES`) whose run lasts at least :data:`PREFILL_AFTER_S` gets its tiles filled at
    set-up (the same bits as filling them as the robot reaches them, sooner).
    ``update(p0 (B, 2), p1 (B, 2), active (B,))`` marks the capsules of radius ``radius`` from
    p0 to p1 (consecutive poses); ``fraction`` (B,) is the covered share of the coverable samples
    in [0, 1] (NaN where nothing is coverable); ``count`` (B,) the covered samples, ``swept`` (B,)
    the samples the steps swept with repeats, ``total`` (B,) the coverable ones.
    """

    def __init__(self, worlds, standoff=0.02, resolution=RESOLUTION, radius=BODY_RADIUS, duration=math.inf):
        self.radius, self.res = float(radius), float(resolution)
        n = len(worlds)
        standoffs = np.broadcast_to(np.asarray(standoff, dtype=float), (n,))
        self._worlds, self._standoffs = list(worlds), standoffs.copy()
        self.spans = [coverable_spans(w, float(s), resolution, radius) for w, s in zip(worlds, standoffs)]
        self.origins = np.array([w.bounds[:2] for w in worlds], dtype=float).reshape(-1, 2)
        self.shapes = np.array([grid_shape(w.bounds, resolution) for w in worlds], dtype=np.int64).reshape(-1, 2)
        self.total = np.array([(last - first + 1).sum() for _, first, last in self.spans], dtype=np.int64)
        self.count = np.zeros(n, dtype=np.int64)
        self.swept = np.zeros(n, dtype=np.int64)
        self._cells, self._none_coverable = np.maximum(self.total, 1), bool((self.total == 0).any())
        tiles = -(-self.shapes // [TILE_ROWS, 64 * TILE_WORDS])  # (B, 2) tile rows, tile columns
        self._tile_cols = tiles[:, 1].copy()
        self._tile_offsets = np.concatenate([[0], np.cumsum(tiles.prod(axis=1))[:-1]]).astype(np.int64)
        self._tile_of = np.full(int(tiles.prod(axis=1).sum()), -1, dtype=np.int64)  # -> pool tile, -1: none yet
        self.pool = np.zeros((0, _TILE), dtype=np.uint64)  # uncovered coverable samples, one bit each
        self._pool_used = 0
        self._dropped = 0  # pool tiles of replaced worlds, unused until the pool is compacted
        self._row_starts = [np.searchsorted(rows, np.arange(ny + 1)) for (rows, _, _), (ny, _) in
                            zip(self.spans, self.shapes.tolist())]
        self._started = np.zeros(n, dtype=bool)  # robots whose first pose is marked
        self._started_all = n == 0
        #: per robot: grid origin (B, 2) m, rows and columns (B, 2), first tile (B,), tile columns (B,)
        self._per_robot = (self.origins, self.shapes.astype(float), self._tile_offsets, self._tile_cols)
        long_runs = np.broadcast_to(np.asarray(duration, dtype=float), (n,)) >= PREFILL_AFTER_S
        self._fill_worlds(np.flatnonzero((tiles.prod(axis=1) <= PREFILL_TILES) & long_runs))

    @property
    def fraction(self):
        """(B,) covered share of each world's coverable samples; NaN for a world without any."""
        return self.share(self.count)

    def share(self, count):
        """(..., B) ``count`` (..., B) covered samples as shares of each world's coverable samples
        (NaN for a world without any)."""
        share = count / self._cells
        if self._none_coverable:
            share[..., self.total == 0] = np.nan
        return share

    @property
    def covered_area(self):
        """(B,) m^2, the covered samples times ``res**2``."""
        return self.count * self.res**2

    @property
    def redundancy(self):
        """(B,) swept samples with repeats over covered ones, minus one: >= 0, NaN before any cover."""
        with np.errstate(invalid="ignore", divide="ignore"):
            out = self.swept / self.count - 1.0
        out[self.count == 0] = np.nan
        return out

    def update(self, p0, p1, active=None):
        """Mark the samples swept from p0 to p1 (B, 2), m, by robots with ``active`` (None: all).

        Consecutive updates of a robot pass consecutive poses (p0: the last update's p1): the
        body's disc at p0 is already marked, so a step marks only what its capsule adds to it.
        """
        self.update_steps(np.stack([p0, p1]), active)

    def update_steps(self, poses, active=None):
        """Mark the N moves between consecutive ``poses`` (N + 1, B, 2), m, of robots with ``active``
        (B,) (None: all) at once, as N calls of :meth:`update` would: the same samples, and returns
        (N, B) int64 the samples each move newly covered (0 for robots not active).

        One call does the work of N with the NumPy calls of one (their cost is what a step of
        few robots spends): each robot's words are marked once with all the moves' bits, which
        are attributed to the first move that swept them.
        """
        n = len(poses) - 1
        idx = None if active is None else np.flatnonzero(active)
        if idx is not None and len(idx) == poses.shape[1]:
            idx = None
        new = np.zeros((n, poses.shape[1]), dtype=np.int64)
        p = poses if idx is None else poses.take(idx, axis=1)
        if p.shape[1] == 0 or n == 0:
            return new
        if not math.isfinite(float(p.sum())):  # a diverged robot marks nothing: move by move
            for s in range(n):
                ok = np.flatnonzero(np.isfinite(p[s:s + 2]).all(axis=(0, 2)))
                if len(ok):
                    rows = ok if idx is None else idx[ok]
                    new[s, rows] = self._marked(p[s:s + 2].take(ok, axis=1), rows)[0]
            return new
        new[:, slice(None) if idx is None else idx] = self._marked(p, idx)
        return new

    def _marked(self, p, idx):
        """Mark the moves of robots ``idx`` (K,; None: all) between consecutive poses ``p``
        (N + 1, K, 2), all finite: (N, K) samples newly covered per move."""
        per = self._per_robot if idx is None else tuple(v.take(idx, axis=0) for v in self._per_robot)
        fresh = None
        if not self._started_all:
            fresh = ~(self._started if idx is None else self._started.take(idx))
        grid = (p - per[0]) / self.res - 0.5  # sample units
        rows, bounds, runs, lengths, window = _crescents(grid[:-1], grid[1:], per[1], self.radius / self.res, fresh)
        new = self._clear(rows, bounds, runs, window, per)
        target = slice(None) if idx is None else idx
        self.count[target] += new.sum(axis=0)
        swept = np.zeros(len(rows) + 1)  # the running sum of the rows' samples (integers as floats: exact)
        np.add.accumulate(lengths.sum(axis=0), out=swept[1:])
        self.swept[target] += (swept[bounds[1:]] - swept[bounds[:-1]]).astype(np.int64)
        if fresh is not None:
            self._started[target] = True
            self._started_all = bool(self._started.all())
        return new

    def _clear(self, rows, bounds, runs, window, per):
        """Clear the bits of the N moves' ``runs`` ((4, N, R) int64 plus ``_BIAS``, :func:`_crescents`) from the
        words ``window`` (first, last) (2, R) of rows ``rows`` (R,) of the robots' grids (robot i's rows
        rows[bounds[i]:bounds[i + 1]]), allocating the tiles first reached; returns (N, K) int64 the bits
        each move cleared first. When more than an eighth of the words hold no uncovered coverable sample
        any more (late in a run), those get no masks (dropping them costs about what masking an eighth
        more words does)."""
        n, k = runs.shape[1], len(bounds) - 1
        first, last = window
        words_per_cell = np.maximum(last - first + 1, 0)
        m = int(words_per_cell.sum())
        if m == 0:
            return np.zeros((n, k), dtype=np.int64)
        cell = np.repeat(np.arange(len(rows)), words_per_cell)  # each touched word's row, robot by robot
        word = np.repeat(first - (np.add.accumulate(words_per_cell) - words_per_cell), words_per_cell) + np.arange(m)
        spans = bounds[1:] - bounds[:-1]
        row_tile = np.repeat(per[2], spans) + (rows >> 8) * np.repeat(per[3], spans)  # (R,) each row's first tile
        tile = row_tile.take(cell, mode="clip") + (word >> 2)  # TILE_ROWS, TILE_WORDS
        where = self._tile_of.take(tile, mode="clip")
        if (where < 0).any():
            self._allocate(np.unique(tile[where < 0]))
            where = self._tile_of.take(tile, mode="clip")
        row_word = (rows & (TILE_ROWS - 1)) * TILE_WORDS  # each row's first word in its tiles
        pos = where * _TILE + row_word.take(cell, mode="clip") + (word & (TILE_WORDS - 1))
        flat = self.pool.reshape(-1)
        old = flat.take(pos, mode="clip")
        live = old != 0  # (a bool array's nonzero and take cost half of flatnonzero's and fancy indexing's)
        if 8 * np.count_nonzero(live) < 7 * m:  # many words without uncovered samples (late in a run): dropped
            live = live.nonzero()[0]
            cell, word, pos, old = cell.take(live), word.take(live), pos.take(live), old.take(live)
        base = (word << 6) + _BIAS
        ends = runs.take(cell, axis=2)  # (4, N, M)
        ends -= base  # from each word's bit 0 (in place: no second array of 4 N M)
        masks = _run_bits(ends[0], ends[1])  # (N, M): left run | right run
        masks |= _run_bits(ends[2], ends[3])
        seen = masks[0].copy()
        for s in range(1, n):  # each move's bits that no earlier move of the block set
            masks[s] &= ~seen
            seen |= masks[s]
        flat[pos] = old & ~seen
        masks &= old
        return _robot_sums(masks, np.searchsorted(cell, bounds))  # each robot's words are contiguous

    def _allocate(self, tiles):
        """Give the flat tile indices ``tiles`` (n,) pool tiles holding their coverable samples."""
        worlds = np.searchsorted(self._tile_offsets, tiles, side="right") - 1
        pieces, counts, corners = [], [], []  # each tile's coverable runs: slices of its world's
        for t, b in zip(tiles.tolist(), worlds.tolist()):
            ty, tx = divmod(t - int(self._tile_offsets[b]), int(self._tile_cols[b]))
            starts = self._row_starts[b]
            lo, hi = int(starts[ty * TILE_ROWS]), int(starts[min((ty + 1) * TILE_ROWS, len(starts) - 1)])
            pieces.append(tuple(v[lo:hi] for v in self.spans[b]))
            counts.append(hi - lo)
            corners.append((ty * TILE_ROWS, tx * 64 * TILE_WORDS))
        row, first, last = (np.concatenate(v) for v in zip(*pieces))
        counts = np.array(counts)
        r0, c0 = (np.repeat(v, counts) for v in np.array(corners, dtype=np.int64).reshape(-1, 2).T)
        key = np.repeat(np.arange(len(tiles)), counts) * TILE_ROWS + (row - r0)  # (tile, row in it), sorted
        inside = np.flatnonzero((first < c0 + 64 * TILE_WORDS) & (last >= c0))  # the runs that reach the tile
        self._store(tiles, key[inside], first[inside], last[inside], c0[inside])

    def _fill_worlds(self, worlds):
        """Give every tile of ``worlds`` (n,) pool tiles holding their coverable samples (the same bits
        as :meth:`_allocate` of those tiles), world by world through a dense (rows, words) array:
        a run's inner words set whole, its end words ORed."""
        counts = self._tile_counts()[worlds]  # room for a quarter more (untouched pages): a few replaced worlds
        self._reserve(int(counts.sum()) * 5 // 4)
        for b, n in zip(worlds.tolist(), counts.tolist()):
            if n == 0:
                continue
            tiles_y, tiles_x = -(-int(self.shapes[b, 0]) // TILE_ROWS), int(self._tile_cols[b])
            row, first, last = self.spans[b]
            words = tiles_x * TILE_WORDS
            fw, lw = first >> 6, last >> 6
            at = row * (words + 1)
            size = tiles_y * TILE_ROWS * (words + 1)
            inner = np.bincount(at + fw + 1, minlength=size) - np.bincount(at + np.maximum(lw, fw + 1), minlength=size)
            full = np.cumsum(inner.reshape(-1, words + 1)[:, :words], axis=1) > 0  # a run's inner words
            dense = np.negative(full.astype(np.uint64)).reshape(-1)  # all bits set there
            one = fw == lw
            head = np.where(one, last + 1 - (fw << 6), 64)  # bits of the first word: first % 64 .. head - 1
            np.bitwise_or.at(dense, row * words + fw, _run_bits(first - (fw << 6), head))
            np.bitwise_or.at(dense, (row * words + lw)[~one], _LOW.take((last - (lw << 6) + 1)[~one]))
            self._tile_of[self._tile_offsets[b] + np.arange(n)] = self._pool_used + np.arange(n)
            self.pool[self._pool_used:self._pool_used + n].reshape(tiles_y, tiles_x, TILE_ROWS, TILE_WORDS)[...] = (
                dense.reshape(tiles_y, TILE_ROWS, tiles_x, TILE_WORDS).transpose(0, 2, 1, 3))
            self._pool_used += n

    def _store(self, tiles, key, first, last, c0):
        """Pool tiles for the flat tile indices ``tiles`` (n,) from the coverable runs that reach them:
        ``key`` (S,) tile (its place in ``tiles``) * TILE_ROWS + row in it, sorted (a row's runs in
        column order), ``first``, ``last`` (S,) their samples, ``c0`` (S,) their tile's first column."""
        bits = np.zeros(len(tiles) * _TILE, dtype=np.uint64)  # the tiles' words, tile by tile
        if len(key):
            # runs along the long axis, (TILE_WORDS, S): NumPy's loops over a 4-long axis cost per row
            later = np.flatnonzero(key[1:] == key[:-1]) + 1  # runs after another of their row
            first[later] = np.maximum(first[later], last[later - 1] + 1)  # disjoint (two share a sample only
            words = (np.arange(TILE_WORDS) * 64)[:, None] + c0  # where an edge meets a row at a sample centre)
            masks = _run_bits(first - words, last + 1 - words)
            # a row's disjoint runs: their XOR is their OR, the XOR of a running XOR's ends
            ends = np.flatnonzero(np.diff(key, append=key[-1] + 1))  # each row's last run
            total = np.bitwise_xor.accumulate(masks, axis=1)
            row_bits = total.take(ends, axis=1)
            row_bits[:, 1:] ^= total.take(ends[:-1], axis=1)
            bits[key.take(ends) * TILE_WORDS + np.arange(TILE_WORDS)[:, None]] = row_bits
        self._tile_of[tiles] = self._pool_used + np.arange(len(tiles))
        self._store_pool(bits.reshape(len(tiles), _TILE))

    def _reserve(self, n):
        """Room in the pool for ``n`` more tiles (grown by doubling at least)."""
        need = self._pool_used + n
        if need > len(self.pool):
            grown = np.zeros((max(need, 2 * len(self.pool), 16), _TILE), dtype=np.uint64)
            grown[: self._pool_used] = self.pool[: self._pool_used]
            self.pool = grown

    def _store_pool(self, tiles):
        """Append ``tiles`` (n, TILE_ROWS * TILE_WORDS) uint64 to the pool."""
        self._reserve(len(tiles))
        self.pool[self._pool_used:self._pool_used + len(tiles)] = tiles
        self._pool_used += len(tiles)

    def replace(self, indices, worlds, standoff=0.02, duration=math.inf):
        """Fresh, uncovered grids of ``worlds`` in place of worlds ``indices`` (the others keep theirs).

        Costs what the new worlds need, not a rebuild: their tile slots are spliced into
        the flat tile index, their old pool tiles dropped (the pool is compacted once half
        of its used tiles are dropped ones or before it would grow, so repeated resets keep it bounded).
        """
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if len(idx) == 0:
            return
        order = np.argsort(idx, kind="stable")
        idx, worlds = idx[order], [list(worlds)[j] for j in order.tolist()]
        standoffs = np.broadcast_to(np.asarray(standoff, dtype=float), (len(worlds),))[order]
        durations = np.broadcast_to(np.asarray(duration, dtype=float), (len(worlds),))[order]
        fresh = CoverageGrid(worlds, standoffs, self.res, self.radius, durations)
        counts = self._tile_counts()
        bounds = np.append(self._tile_offsets, self._tile_offsets[-1] + counts[-1])
        for b in idx.tolist():  # the replaced worlds' tiles are dropped first, so the pool can make room
            old = self._tile_of[bounds[b]:bounds[b + 1]]
            self._dropped += int(np.count_nonzero(old >= 0))
            old[:] = -1
        if 2 * self._dropped > self._pool_used or (
                self._dropped and self._pool_used + fresh._pool_used > len(self.pool)):  # rather than grow it
            self._compact()
        fresh._tile_of[fresh._tile_of >= 0] += self._pool_used  # its filled tiles (small worlds') join the pool
        self._store_pool(fresh.pool[:fresh._pool_used])
        pieces, at, fresh_counts = [], 0, fresh._tile_counts()
        for j, b in enumerate(idx.tolist()):
            pieces += [self._tile_of[at:bounds[b]], fresh._tile_of[fresh._tile_offsets[j]:][:fresh_counts[j]]]
            at = bounds[b + 1]
        self._tile_of = np.concatenate(pieces + [self._tile_of[at:]])
        counts[idx] = fresh_counts
        self._tile_offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        for j, b in enumerate(idx.tolist()):
            self._worlds[b], self.spans[b], self._row_starts[b] = worlds[j], fresh.spans[j], fresh._row_starts[j]
        self._standoffs[idx] = standoffs
        for name in ("origins", "shapes", "total", "_tile_cols"):
            getattr(self, name)[idx] = getattr(fresh, name)
        self.count[idx], self.swept[idx], self._started[idx], self._started_all = 0, 0, False, False
        self._cells, self._none_coverable = np.maximum(self.total, 1), bool((self.total == 0).any())
        self._per_robot = (self.origins, self.shapes.astype(float), self._tile_offsets, self._tile_cols)

    def _tile_counts(self):
        """(B,) how many tiles each world's grid has."""
        return -(-self.shapes[:, 0] // TILE_ROWS) * self._tile_cols

    def _compact(self):
        """Move the allocated tiles to the front of the pool, in pool order, forgetting dropped ones
        (1,024 tiles, 8 MB, at a time: each goes to a slot at or before its own)."""
        live = np.flatnonzero(self._tile_of >= 0)
        live = live[np.argsort(self._tile_of[live], kind="stable")]
        slots = self._tile_of[live]
        for at in range(0, len(live), 1024):
            chunk = slots[at:at + 1024]
            self.pool[at:at + len(chunk)] = self.pool[chunk]
        self._tile_of[live] = np.arange(len(live))
        self._pool_used, self._dropped = len(live), 0

    def world_grid(self, b, factor=1):
        """(coverable, covered) bool grids of world ``b``: its samples, or with ``factor`` > 1 cells of
        ``factor`` x ``factor`` samples, coverable or covered where any of theirs is (for plots and
        tests); the first cell's centre is ``origins[b] + factor * res / 2``."""
        ny, nx = self.shapes[b].tolist()
        coverable = np.zeros((ny, nx + 1), dtype=np.int8)
        rows, first, last = self.spans[b]
        np.add.at(coverable, (rows, first), 1)
        np.add.at(coverable, (rows, last + 1), -1)
        coverable = np.cumsum(coverable, axis=1)[:, :nx] > 0
        tiles_y, tiles_x = -(-ny // TILE_ROWS), int(self._tile_cols[b])
        uncovered = np.ones((tiles_y * TILE_ROWS, tiles_x * 64 * TILE_WORDS), dtype=bool)
        first_tile = int(self._tile_offsets[b])
        for t in np.flatnonzero(self._tile_of[first_tile:first_tile + tiles_y * tiles_x] >= 0).tolist():
            ty, tx = divmod(t, tiles_x)
            bits = self.pool[self._tile_of[first_tile + t]].reshape(TILE_ROWS, TILE_WORDS).view(np.uint8)
            uncovered[ty * TILE_ROWS:(ty + 1) * TILE_ROWS, tx * 256:(tx + 1) * 256] = np.unpackbits(
                bits, axis=1, bitorder="little").astype(bool)
        covered = coverable & ~uncovered[:ny, :nx]
        if factor == 1:
            return coverable, covered
        return _blocks(coverable, factor), _blocks(covered, factor)


def _blocks(mask, factor):
    """(ceil(ny / f), ceil(nx / f)) bool: which f x f blocks of ``mask`` (ny, nx) hold a True."""
    ny, nx = mask.shape
    padded = np.zeros((-(-ny // factor) * factor, -(-nx // factor) * factor), dtype=bool)
    padded[:ny, :nx] = mask
    return padded.reshape(padded.shape[0] // factor, factor, -1, factor).any(axis=(1, 3))


def coverable_mask(world, standoff=0.02, factor=8):
    """(mask, x0, y0, cell) for display: :meth:`CoverageGrid.world_grid`'s coverable cells of
    ``factor`` x ``factor`` samples (1 cm by default) and the first cell's centre (m)."""
    grid = CoverageGrid([world], standoff, duration=0.0)  # a picture: no run repays a fill
    cell = factor * grid.res
    x0, y0 = (grid.origins[0] + cell / 2).tolist()
    return grid.world_grid(0, factor)[0], x0, y0, cell


def _crescents(a, b, shape, r, fresh):
    """What the capsules of radius ``r`` from a to b (N, K, 2, sample units: N moves of K robots)
    add on each sample row to the discs at ``a`` (none at the first move of ``fresh`` (K,) robots;
    None: no robot is), clipped to the grids of ``shape`` (K, 2) rows, columns. Each robot gets the
    rows its N moves span (none if :func:`_still`), the robots' rows one after another, R in all.
    Returns (rows (R,) int64; bounds (K + 1,) int64, robot i's rows being rows[bounds[i]:bounds[i + 1]];
    runs (4, N, R) int64 plus ``_BIAS``: per move and row the first sample and the end (last + 1) of
    the run left of the disc, then of the run right of it (together the capsule's run less the disc's;
    empty where end <= first); lengths (N, R) float, their samples; window (first, last) (2, R) int64,
    the words that each row's runs of the N moves reach).

    The float operations are :func:`capsule_rows`' and the disc's, element by element (so the
    samples are the same), on whole (N, R) arrays: NumPy's loops over a broadcast operand or
    against a scalar bound are several times slower than over two arrays of one shape. A robot's
    rows are only its own (no padding to the widest robot's: 13 % fewer rows at 64 worlds).
    """
    n, k = a.shape[:2]
    x = ax = a[..., 0]  # (N, K)
    ay, by = a[..., 1], b[..., 1]
    j0 = np.maximum(np.ceil(np.minimum(ay, by) - r), 0.0)
    j1 = np.minimum(np.floor(np.maximum(ay, by) + r), shape[:, 0] - 1)
    first_row = j0.min(axis=0)  # (K,)
    dx, dy = b[..., 0] - ax, by - ay
    spans = np.maximum(j1.max(axis=0) - first_row + 1.0, 0.0)
    spans[_still(ax[0], dx, dy, fresh)] = 0.0
    spans = spans.astype(np.intp)
    bounds = np.zeros(k + 1, dtype=np.int64)
    np.add.accumulate(spans, out=bounds[1:])
    rows = np.repeat(first_row - bounds[:-1], spans)
    rows += np.arange(bounds[-1], dtype=float)  # (R,) integers as floats
    length = np.hypot(dx, dy)
    inv = 1.0 / np.where(dy == 0.0, 1e-300, dy)  # as capsule_rows
    reach = np.abs(inv) * (r * dx / np.where(length == 0.0, 1.0, length))
    # the per-move terms row by row, (9, N, R), in one repeat; t, t_hi, reach, ei (slots 5-8) end as the four runs
    terms = np.repeat(np.stack([ax, dx, dy, np.abs(r * inv), ay, j1, j0, reach, inv]), spans, axis=2)
    ax, dx, dy, half_t, e, t, t_hi, reach, ei = terms
    full = e.shape
    root, lengths = _scratch(full, 2)[1]
    zero, one, off = _constants(full)
    off_capsule = np.less(rows, t_hi)  # rows < j0 | rows > j1 (read before t and t_hi are overwritten)
    off_capsule |= rows > t
    np.subtract(rows, e, out=e)
    np.multiply(e, ei, out=ei)  # e * inv
    np.minimum(np.add(ei, half_t, out=t_hi), one, out=t_hi)
    t_lo = np.maximum(np.subtract(ei, half_t, out=half_t), zero, out=half_t)
    off_capsule |= t_lo > t_hi
    c_first = _capsule_end(e, np.subtract(ei, reach, out=t), t_lo, t_hi, dx, dy, r, zero, root, -1.0)  # its lo
    c_end = _capsule_end(e, np.add(ei, reach, out=ei), t_lo, t_hi, dx, dy, r, zero, root, 1.0)  # its hi
    np.maximum(np.ceil(np.add(c_first, ax, out=c_first), out=c_first), zero, out=c_first)
    c_first[off_capsule] = _EMPTY  # past every grid
    np.floor(np.add(c_end, ax, out=c_end), out=c_end)
    c_end += 1.0
    np.maximum(np.minimum(c_end, np.repeat(shape[:, 1], spans), out=c_end), zero, out=c_end)  # last sample + 1
    q = np.subtract(r * r, np.multiply(e, e, out=e), out=e)  # (off it, hi may be -1e300)
    half = np.sqrt(np.maximum(q, zero, out=reach), out=reach)
    centre, gone = ax, q  # q's array is scratch from here
    if fresh is not None or _whole_column(x):  # else off the disc's rows (half = 0) its run is empty: no gone
        # gone: 0 on the disc's rows, -2^40 off them (|q| >= 1e-13 there) and at a fresh robot's first move. The
        # disc's centre ax + gone is ax itself where gone is 0 (x + 0 is x), so the disc's runs are the same floats;
        # elsewhere it is about 2^40 left of every grid, and so is its run (half is 0 there): nothing is cut out
        gone = np.maximum(np.multiply(np.minimum(q, zero, out=q), 1e30, out=q), off, out=q)
        if fresh is not None:
            gone[0, np.repeat(fresh, spans)] = -_EMPTY
        centre = np.add(ax, gone, out=ax)
    d_first = np.ceil(np.subtract(centre, half, out=t_hi), out=t_hi)
    d_end = np.floor(np.add(centre, half, out=half), out=half)
    d_end += 1.0
    left_end, right_first = np.minimum(c_end, d_first, out=d_first), np.maximum(c_first, d_end, out=d_end)
    n_left = np.maximum(np.subtract(left_end, c_first, out=gone), zero, out=gone)
    n_right = np.maximum(np.subtract(c_end, right_first, out=dy), zero, out=dy)
    np.add(n_left, n_right, out=lengths)
    left, right = np.minimum(n_left, one, out=n_left), np.minimum(n_right, one, out=n_right)  # 1: the run has samples
    none = np.multiply(np.subtract(one, np.minimum(lengths, one, out=ax), out=ax), _EMPTY, out=ax)  # no samples: no window
    span_first = np.multiply(np.subtract(right_first, c_first, out=dx), left, out=dx)
    np.subtract(right_first, span_first, out=span_first)  # the first sample of the runs of a move and row
    span_first += none
    span_end = np.multiply(np.subtract(c_end, left_end, out=left), right, out=left)
    span_end += left_end
    span_end -= none
    window = np.empty((2, full[1]))
    np.minimum.reduce(span_first, axis=0, out=window[0])
    np.maximum.reduce(span_end, axis=0, out=window[1])
    window[1] -= 1.0
    window *= 1.0 / 64.0
    window = _to_int(np.floor(window, out=window))  # (first, last) word of each row's runs
    runs = terms[5:9]  # c_first, left_end, right_first, c_end: integers as floats, to int64 in one pass
    runs += _MAGIC
    return rows.astype(np.int64), bounds, runs.view(np.int64), lengths, window


def _whole_column(x):
    """Whether any of the moves' start columns ``x`` (N, K, sample units) is a whole number.

    Off its rows the disc's run is [ceil(x - 0), floor(x + 0) + 1), empty unless x is whole: then the
    capsule's run there is left whole (one run, not cut out: :func:`_crescents` moves the disc off
    those rows, `gone`), and otherwise it is the same samples (at most cut in two at x's column, the
    same bits, lengths and window)."""
    return bool(np.equal(x, np.floor(x)).any())


def _still(x, dx, dy, fresh):
    """(K,) bool: robots whose N moves (N, K) ``dx``, ``dy`` from column ``x`` (K,) (sample units)
    provably add no sample to their discs, so :func:`_crescents` gives them no rows: every move still
    (dx = dy = 0), not ``fresh`` (K,) (a fresh robot's first move has no disc), x not a whole column.

    Why exact: with dx = dy = 0, t dy and t dx are 0 for every clipped t, so each capsule end's root
    is the disc's half = sqrt(max(r^2 - e^2, 0)) (the same operations) and the capsule's run is
    [ceil(-half + x), floor(half + x) + 1) clipped to the grid. On the disc's rows (gone = 0) the disc's
    run is the same floats, unclipped, and both crescents are empty. Off them half = 0 and the disc's run
    lies at or left of x (gone <= 0), so only [ceil(x), floor(x) + 1) can remain: empty unless x is an
    integer (where the capsule test keeps a row the disc misses; such robots are computed). Off the
    capsule's rows its run starts past the grid (_EMPTY) anyway."""
    still = ~np.logical_or.reduce(np.logical_or(dx, dy), axis=0)
    if fresh is not None:
        still &= ~fresh
    return still & (x != np.floor(x))


def _capsule_end(e, t, t_lo, t_hi, dx, dy, r, zero, root, side):
    """(N, R) :func:`capsule_rows`' ``hi`` (``side`` 1) or ``lo`` (-1) from its unclipped ``t``
    (overwritten and returned; ``root``: scratch), by the same float operations."""
    np.minimum(np.maximum(t, t_lo, out=t), t_hi, out=t)
    np.multiply(t, dy, out=root)
    np.sqrt(np.maximum(np.subtract(r * r, np.square(np.subtract(e, root, out=root), out=root), out=root), zero,
                       out=root), out=root)
    t *= dx
    return np.add(t, root, out=t) if side > 0 else np.subtract(t, root, out=t)


_SCRATCH = threading.local()  # each thread's own buffer: grids stepped in threads do not share it
_SCRATCH_MAX = 1 << 16  #: elements kept per scratch array (2 of them now: 1 MB at most per thread)


def _scratch(shape, count):
    """(block (count, *shape) float64, its ``count`` arrays as a tuple): scratch in one kept buffer of this
    thread (reused, so no fresh pages a call), valid until its next call; fresh past :data:`_SCRATCH_MAX`
    elements an array."""
    size = math.prod(shape)
    if size > _SCRATCH_MAX:  # a long jump's rows: not kept
        block = np.empty((count,) + tuple(shape))
        return block, tuple(block)
    key = (tuple(shape), count)
    if getattr(_SCRATCH, "key", None) == key:  # the last call's (a batch's blocks repeat their shapes)
        return _SCRATCH.views
    buffer = getattr(_SCRATCH, "buffer", None)
    if buffer is None or buffer.size < size * count:
        kept = 0 if buffer is None else buffer.size // count
        buffer = _SCRATCH.buffer = np.empty(min(max(size, 2 * kept), _SCRATCH_MAX) * count)
    block = buffer[:size * count].reshape((count,) + tuple(shape))
    _SCRATCH.key, _SCRATCH.views = key, (block, tuple(block))
    return _SCRATCH.views


_CONSTANTS = [np.zeros((3, 0)), None]  # the values (3, kept); the last shape asked and its views
_CONSTANTS_MAX = 1 << 18  #: elements kept (6 MB): 64 robots' blocks of 6 moves need about 24,000


def _constants(shape):
    """(0, 1, -2^40) float64 arrays of ``shape`` (read-only views of one growing buffer): NumPy's
    maximum / minimum against an array of one shape take its fast loops, against a scalar not."""
    size = math.prod(shape)
    if size > _CONSTANTS_MAX:  # a long jump's rows: not kept
        return tuple(np.full(shape, v) for v in (0.0, 1.0, -_EMPTY))
    shape, last = tuple(shape), _CONSTANTS[1]  # one read: another thread may replace it meanwhile
    if last is not None and last[0] == shape:  # the views of the last call
        return last[1]
    values = _CONSTANTS[0]
    if values.shape[1] < size:
        kept = min(max(size, 2 * values.shape[1]), _CONSTANTS_MAX)
        values = np.repeat([[0.0], [1.0], [-_EMPTY]], kept, axis=1)
        values.flags.writeable = False
        _CONSTANTS[0] = values
    views = tuple(c[:size].reshape(shape) for c in values)
    _CONSTANTS[1] = (shape, views)
    return views


_MAGIC = 1.5 * 2.0**52  # v + _MAGIC holds an integer v (|v| < 2^51) in its low mantissa bits, exactly
_BIAS = int(np.array(_MAGIC).view(np.int64))  # ... so its bits as int64 are v + _BIAS


def _to_int(v):
    """int64 (same shape): ``v`` float64, integers of magnitude below 2^51 (overwritten), exactly
    ``v.astype(np.int64)`` (a float-to-int cast is several times slower than an add)."""
    v += _MAGIC
    return v.view(np.int64) - _BIAS


def _robot_sums(masks, bounds):
    """(N, K) int64: the bits of ``masks`` (N, M) uint64 in each robot's words ``bounds[i]:bounds[i + 1]``
    ((K + 1,) ascending, from 0 to M)."""
    n, m = masks.shape
    counts = np.empty((n, m + 1), dtype=np.uint8)  # each word's bits, and a 0 past the last word
    np.bitwise_count(masks, out=counts[:, :m])
    counts[:, m] = 0
    starts = bounds[:-1]
    sums = np.add.reduceat(counts, starts, axis=1, dtype=np.uint32)  # (< 2^26 words a robot: no overflow; for an
    sums *= starts < bounds[1:]  # empty range reduceat gives the word at its start (another robot's, or the 0 past
    return sums.astype(np.int64)  # the last): robots without words get 0


def _run_bits(first, end):
    """uint64 (same shape): bits first..end-1 of a word (positions, any ints, clipped to 0..64 by
    ``take``; none where end <= first)."""
    return _LOW.take(end, mode="clip") & _HIGH.take(first, mode="clip")
