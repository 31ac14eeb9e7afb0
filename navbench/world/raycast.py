"""Exact float64 ray casting against segments and true circles, batched.

Three kernels, all pure functions over arrays:

* :func:`cast_dense` - every ray against every primitive of one world (the
  simple reference, used by :meth:`navbench.world.World.cast_rays`);
* :func:`cast_rays_batch` - rays with their own origins (IR sensors) in B
  worlds at once, after dropping primitives beyond reach of each robot
  (:func:`cast_lone`: the same for one robot, on Python numbers);
* :func:`cast_fan` - a lidar fan of evenly spaced beams per robot: each
  candidate primitive's angular interval becomes a beam-index range, only
  those (primitive, beam) pairs are tested, first hits are scattered with
  ``np.minimum.at`` (see ``../shared/performance.md``).

Distances are measured from the ray origin along a unit direction; a ray that
hits nothing within ``max_range`` returns ``max_range``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

TWO_PI = 2.0 * np.pi
GRID_CELL = 0.25  #: m, cell side of the static broad-phase grid
GRID_REACH = 0.15  #: m, the largest reach the grid answers (IR rays, contacts); beyond it, a full scan


def wrap_angle(a):
    """Wrap angles (rad) to [-pi, pi) with a floor-based wrap (faster than np.mod)."""
    return a - TWO_PI * np.floor((a + np.pi) / TWO_PI)


def ray_segment_distance(ox, oy, dx, dy, ax, ay, bx, by):
    """Distance along unit rays (o, d) to segments a-b, elementwise; inf on a miss."""
    ex = bx - ax
    ey = by - ay
    wx = ax - ox
    wy = ay - oy
    denom = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (wx * ey - wy * ex) / denom
        s = (wx * dy - wy * dx) / denom
    hit = (denom != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(hit, t, np.inf)


def ray_circle_distance(ox, oy, dx, dy, cx, cy, r):
    """Distance along unit rays to circles (c, r), elementwise; 0 inside, inf on a miss."""
    wx = ox - cx
    wy = oy - cy
    b = dx * wx + dy * wy
    c = wx * wx + wy * wy - r * r
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where(t >= 0.0, t, np.inf)  # a ray that misses (disc < 0) has t NaN, which fails t >= 0
    return np.where(c <= 0.0, 0.0, t)


def point_segment_offset(px, py, ax, ay, bx, by):
    """(dx, dy): points p minus their closest points on segments a-b, elementwise (m)."""
    ex = bx - ax
    ey = by - ay
    length2 = ex * ex + ey * ey
    if isinstance(length2, float):  # one segment as Python numbers: the same values, without masks
        if length2 > 0.0:
            u = np.minimum(np.maximum(((px - ax) * ex + (py - ay) * ey) / length2, 0.0), 1.0)
        else:  # a point (or NaN): u = 0, as the masks give
            u = np.zeros(np.broadcast_shapes(np.shape(px), np.shape(py)))
        return px - (ax + u * ex), py - (ay + u * ey)
    positive = length2 > 0.0
    u = ((px - ax) * ex + (py - ay) * ey) / np.where(positive, length2, 1.0)
    u = np.minimum(np.maximum(np.where(positive, u, 0.0), 0.0), 1.0)
    return px - (ax + u * ex), py - (ay + u * ey)


def point_segment_distance(px, py, ax, ay, bx, by):
    """Euclidean distance from points p to segments a-b, elementwise (m)."""
    return np.hypot(*point_segment_offset(px, py, ax, ay, bx, by))


def cast_dense(origins, angles, segments, circles, max_range, chunk=4096):
    """All rays against all primitives of one world.

    origins: (N, 2) m; angles: (N,) rad (world frame); segments: (S, 4) rows
    (ax, ay, bx, by) m; circles: (C, 3) rows (cx, cy, r) m. Returns (N,) m,
    ``max_range`` where nothing is hit (0 for an origin inside a circle; an
    origin inside a polygon is not detected here).
    """
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    angles = np.asarray(angles, dtype=float).reshape(-1)
    out = np.full(len(angles), float(max_range))
    segs = np.asarray(segments, dtype=float).reshape(-1, 4)
    circs = np.asarray(circles, dtype=float).reshape(-1, 3)
    for lo in range(0, len(angles), chunk):
        o = origins[lo : lo + chunk, :, None]
        dx = np.cos(angles[lo : lo + chunk])[:, None]
        dy = np.sin(angles[lo : lo + chunk])[:, None]
        best = out[lo : lo + chunk]
        if len(segs):
            t = ray_segment_distance(o[:, 0], o[:, 1], dx, dy, *segs.T)
            best = np.minimum(best, t.min(axis=1))
        if len(circs):
            t = ray_circle_distance(o[:, 0], o[:, 1], dx, dy, *circs.T)
            best = np.minimum(best, t.min(axis=1))
        out[lo : lo + chunk] = best
    return out


@dataclass(frozen=True)
class BatchGeometry:
    """The static primitives of B worlds, concatenated.

    segments: (S, 4) m; segment_world: (S,) int, the world each belongs to;
    circles: (C, 3) m; circle_world: (C,) int.
    """

    n_worlds: int
    segments: np.ndarray
    segment_world: np.ndarray
    circles: np.ndarray
    circle_world: np.ndarray

    @classmethod
    def from_arrays(cls, per_world):
        """Build from a sequence of (segments (S_b, 4), circles (C_b, 3)) per world."""
        segs = [np.asarray(s, dtype=float).reshape(-1, 4) for s, _ in per_world]
        circs = [np.asarray(c, dtype=float).reshape(-1, 3) for _, c in per_world]
        return cls(
            n_worlds=len(segs),
            segments=np.concatenate(segs) if segs else np.zeros((0, 4)),
            segment_world=np.repeat(np.arange(len(segs)), [len(s) for s in segs]),
            circles=np.concatenate(circs) if circs else np.zeros((0, 3)),
            circle_world=np.repeat(np.arange(len(circs)), [len(c) for c in circs]),
        )

    def replaced(self, indices, per_world):
        """This geometry with worlds ``indices`` (K,) holding ``per_world`` (K (segments, circles)) instead:
        the arrays of a fresh :meth:`from_arrays` of the new batch, and its grid if this one's was
        built, spliced from O(K) pieces (no per-world work for the others)."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        order = np.argsort(idx, kind="stable")
        idx, fresh = idx[order], BatchGeometry.from_arrays([per_world[j] for j in order])
        parts = {}
        for name in ("segment", "circle"):
            rows, world = getattr(self, f"{name}s"), getattr(self, f"{name}_world")
            new_rows, new_world = getattr(fresh, f"{name}s"), getattr(fresh, f"{name}_world")
            bounds, fresh_bounds = world_bounds(world, self.n_worlds), world_bounds(new_world, len(idx))
            blocks = [new_rows[fresh_bounds[j]:fresh_bounds[j + 1]] for j in range(len(idx))]
            spliced, new_bounds = splice_rows(rows, bounds, idx, blocks)
            parts[name] = (spliced, np.repeat(np.arange(self.n_worlds), np.diff(new_bounds)),
                           (bounds, fresh_bounds, new_bounds))
        out = BatchGeometry(self.n_worlds, parts["segment"][0], parts["segment"][1], parts["circle"][0],
                            parts["circle"][1])
        if "grid" in self.__dict__:  # cached_property's slot
            out.__dict__["grid"] = self.grid.replaced(idx, fresh.grid, parts["segment"][2], parts["circle"][2])
        return out

    def near(self, centres, reach, worlds=None):
        """Primitives within ``reach`` (m) of each world's point ``centres`` (B, 2).

        ``worlds`` (B,) bool limits the scan to those worlds. Returns (segment
        indices, circle indices) of the candidates.
        """
        seg_idx = np.arange(len(self.segments)) if worlds is None else np.flatnonzero(worlds[self.segment_world])
        s = self.segments[seg_idx]
        c = centres[self.segment_world[seg_idx]]
        d = point_segment_distance(c[:, 0], c[:, 1], s[:, 0], s[:, 1], s[:, 2], s[:, 3])
        circ_idx = np.arange(len(self.circles)) if worlds is None else np.flatnonzero(worlds[self.circle_world])
        cc = centres[self.circle_world[circ_idx]]
        circles = self.circles[circ_idx]
        dc = np.hypot(cc[:, 0] - circles[:, 0], cc[:, 1] - circles[:, 1])
        return seg_idx[d <= reach], circ_idx[dc - circles[:, 2] <= reach]

    @cached_property
    def grid(self):
        """The static broad phase: :class:`Grid` over every world."""
        return Grid(self)

    def candidates(self, centres, worlds, reach):
        """Primitives that may lie within ``reach`` (m) of ``centres`` (K, 2) in worlds ``worlds`` (K,).

        Returns ((owner, segment) index pairs, (owner, circle) index pairs),
        owner indexing ``centres``: a superset of the primitives within reach
        (from the grid if ``reach <= GRID_REACH``, else every primitive of the world).
        """
        if reach <= GRID_REACH:
            return self.grid.query(centres, worlds)
        remap = np.full(self.n_worlds, -1)
        remap[worlds] = np.arange(len(worlds))
        seg_owner, circ_owner = remap[self.segment_world], remap[self.circle_world]
        segs, circs = np.flatnonzero(seg_owner >= 0), np.flatnonzero(circ_owner >= 0)
        return (seg_owner[segs], segs), (circ_owner[circs], circs)


class Grid:
    """A uniform grid per world listing the primitives within :data:`GRID_REACH` of each cell.

    A primitive is listed in every cell its bounding box, grown by the reach,
    overlaps, so a cell's list holds every primitive within the reach of any
    point of the cell (and a few more).
    """

    def __init__(self, geometry):
        g = geometry
        lo = np.full((g.n_worlds, 2), np.inf)
        hi = np.full((g.n_worlds, 2), -np.inf)
        boxes = {"segments": _boxes_of_segments(g.segments), "circles": _boxes_of_circles(g.circles)}
        for (blo, bhi), world in ((boxes["segments"], g.segment_world), (boxes["circles"], g.circle_world)):
            np.minimum.at(lo, world, blo)
            np.maximum.at(hi, world, bhi)
        empty = ~np.isfinite(lo[:, 0])
        lo[empty], hi[empty] = 0.0, 0.0
        self.origin = lo - GRID_REACH
        self.shape = np.maximum(np.ceil((hi + GRID_REACH - self.origin) / GRID_CELL).astype(np.int64), 1)  # nx, ny
        self.offset = _offsets(self.shape)
        n_cells = int((self.shape[:, 0] * self.shape[:, 1]).sum())
        self.segments = self._cell_lists(*boxes["segments"], g.segment_world, n_cells)
        self.circles = self._cell_lists(*boxes["circles"], g.circle_world, n_cells)
        for a in (*self.segments, *self.circles):  # cell_items hands out views of them
            a.flags.writeable = False
        self._lists = {}  # world -> its part of the grid as Python numbers, for cell_items

    def replaced(self, idx, fresh, segment_bounds, circle_bounds):
        """This grid with worlds ``idx`` (K,) sorted replaced by the K worlds of ``fresh`` (their own
        :class:`Grid`): the grid a fresh build over the new batch gives, array for array.
        ``*_bounds``: (old, fresh, new) first primitive index of each world, (B + 1,), (K + 1,), (B + 1,)."""
        out = Grid.__new__(Grid)
        out.origin, out.shape = self.origin.copy(), self.shape.copy()
        out.origin[idx], out.shape[idx] = fresh.origin, fresh.shape
        out.offset = _offsets(out.shape)
        cells, fresh_cells = self._cell_bounds(), fresh._cell_bounds()
        for name, (old_b, fresh_b, new_b) in (("segments", segment_bounds), ("circles", circle_bounds)):
            (start, items), (fresh_start, fresh_items) = getattr(self, name), getattr(fresh, name)
            item_bounds, fresh_item_bounds = start[cells], fresh_start[fresh_cells]
            # a kept world's items are renumbered by the primitives gained before it; its cells' starts
            # move by the items gained before it
            blocks = [fresh_items[fresh_item_bounds[j]:fresh_item_bounds[j + 1]] - fresh_b[j] + new_b[b]
                      for j, b in enumerate(idx.tolist())]
            new_items, new_item_bounds = splice_rows(items, item_bounds, idx, blocks,
                                                     np.diff(fresh_b) - np.diff(old_b)[idx])
            firsts = [fresh_start[fresh_cells[j]:fresh_cells[j + 1]] - fresh_item_bounds[j] + new_item_bounds[b]
                      for j, b in enumerate(idx.tolist())]
            new_start, _ = splice_rows(start[:-1], cells, idx, firsts,
                                       np.diff(fresh_item_bounds) - np.diff(item_bounds)[idx])
            lists = (np.append(new_start, len(new_items)), new_items)
            for a in lists:
                a.flags.writeable = False
            setattr(out, name, lists)
        out._lists = {}
        return out

    def _cell_bounds(self):
        """(B + 1,) the first cell of each world in the flat cell lists, and their end."""
        return np.append(self.offset, self.offset[-1] + self.shape[-1, 0] * self.shape[-1, 1])

    def _cell(self, xy, worlds):
        """(ix, iy) cell indices (clipped to the grid) of points ``xy`` (K, 2) in ``worlds``."""
        i = np.floor((xy - self.origin.take(worlds, axis=0)) / GRID_CELL).astype(np.int64)  # take: a faster row gather
        return np.minimum(np.maximum(i, 0), self.shape.take(worlds, axis=0) - 1)

    def _cell_lists(self, blo, bhi, world, n_cells):
        """CSR (start (cells + 1,), items) of the primitives listed in each cell."""
        i0 = self._cell(blo - GRID_REACH, world)
        i1 = self._cell(bhi + GRID_REACH, world)
        nx = i1[:, 0] - i0[:, 0] + 1
        count = nx * (i1[:, 1] - i0[:, 1] + 1)
        prim, k = _expand(np.zeros(len(count), dtype=np.int64), count)
        cells = (self.offset[world[prim]] + (i0[prim, 1] + k // nx[prim]) * self.shape[world[prim], 0]
                 + i0[prim, 0] + k % nx[prim])
        order = np.argsort(cells, kind="stable")
        start = np.concatenate([[0], np.cumsum(np.bincount(cells, minlength=n_cells))])
        return start, prim[order]

    def cell_items(self, world, x, y):
        """(segment indices, circle indices) listed in the cell holding (x, y) m in ``world``: the
        cell :meth:`query` looks up, found with the same float operations on Python numbers."""
        if world not in self._lists:  # built on first use, for lone robots: that world's cells only
            first, end = (int(c) for c in self._cell_bounds()[world:world + 2])
            self._lists[world] = (self.origin[world].tolist(), self.shape[world].tolist(),
                                  self.segments[0][first:end + 1].tolist(), self.circles[0][first:end + 1].tolist())
        (ox, oy), (nx, ny), seg_start, circ_start = self._lists[world]
        ix = min(max(_floor((x - ox) / GRID_CELL), 0), nx - 1)
        iy = min(max(_floor((y - oy) / GRID_CELL), 0), ny - 1)
        cell = iy * nx + ix
        return (self.segments[1][seg_start[cell]:seg_start[cell + 1]],
                self.circles[1][circ_start[cell]:circ_start[cell + 1]])

    def query(self, centres, worlds):
        """((owner, segment), (owner, circle)) pairs of the cells holding ``centres`` (K, 2) in ``worlds`` (K,)."""
        i = self._cell(centres, worlds)
        cell = self.offset[worlds] + i[:, 1] * self.shape[:, 0][worlds] + i[:, 0]
        out = []
        for start, items in (self.segments, self.circles):
            first = start[cell]
            count = start[cell + 1] - first
            if not np.count_nonzero(count):  # the common case away from solids
                out.append((_NONE, _NONE))
                continue
            owner, pos = _expand(first, count)
            out.append((owner, items[pos]))
        return tuple(out)


def _offsets(shape):
    """(B,) the first cell of each world's grid of ``shape`` (B, 2) cells in the flat cell lists."""
    sizes = shape[:, 0] * shape[:, 1]
    return np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)


def world_bounds(world, n_worlds):
    """(B + 1,) where each world's rows start in rows grouped by world (``world``: (N,) sorted world
    indices), and their end."""
    return np.searchsorted(world, np.arange(n_worlds + 1))


def splice_rows(rows, bounds, idx, blocks, gains=None):
    """``rows`` grouped by world (world b's: ``rows[bounds[b]:bounds[b + 1]]``) with the groups of the
    worlds ``idx`` (K,) sorted replaced by ``blocks``: (the new rows, their bounds (B + 1,)), in O(K)
    slices. ``gains`` (K,): with index rows, what replacing each world adds to the rows after it (the
    index shift of the kept worlds' rows)."""
    pieces, at, shift = [], 0, 0
    for j, (b, block) in enumerate(zip(idx.tolist(), blocks)):
        kept = rows[at:bounds[b]]
        pieces += [kept + shift if shift else kept, block]
        at = bounds[b + 1]
        shift += 0 if gains is None else int(gains[j])
    pieces.append(rows[at:] + shift if shift else rows[at:])
    sizes = np.diff(bounds)
    sizes[idx] = [len(block) for block in blocks]
    return np.concatenate(pieces), np.concatenate([[0], np.cumsum(sizes)])


def _floor(v):
    """``math.floor`` of a Python float, or for NaN and infinities the integer NumPy's
    ``floor(...).astype(np.int64)`` gives (what :meth:`Grid._cell` computes; no exception)."""
    if math.isfinite(v):
        return math.floor(v)
    with np.errstate(invalid="ignore"):
        return int(np.floor(np.array([v])).astype(np.int64)[0])


#: m, how far clear of every primitive a lone fan's origin must be for :meth:`FanCaster._cast_one` (a
#: robot's centre is a body radius off)
LONE_CLEARANCE = 1e-6

_NONE = np.zeros(0, dtype=np.int64)
_NONE.flags.writeable = False


def _boxes_of_segments(s):
    return np.minimum(s[:, :2], s[:, 2:]), np.maximum(s[:, :2], s[:, 2:])


def _boxes_of_circles(c):
    return c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]


def cast_rays_batch(geometry, centres, origins, angles, max_range, worlds=None, reach=None):
    """Rays with individual origins in B worlds (IR sensors).

    geometry: :class:`BatchGeometry`; centres: (K, 2) robot centres, m, in
    worlds ``worlds`` (K,) (default: world k for row k); origins: (K, R, 2) m;
    angles: (K, R) rad, world frame. ``reach`` (m) bounds how far from its
    centre a ray can hit, ``max_range + max|origin - centre|`` (computed if
    None; callers with fixed sensor offsets pass it). Returns (K, R) m.
    """
    n_robots, n_rays = angles.shape
    worlds = np.arange(n_robots) if worlds is None else np.asarray(worlds)
    if reach is None:
        reach = max_range + np.max(np.hypot(*(origins - centres[:, None, :]).transpose(2, 0, 1)))
    out = np.full(n_robots * n_rays, float(max_range))
    dirs_x = np.cos(angles).ravel()
    dirs_y = np.sin(angles).ravel()
    ox = origins[..., 0].ravel()
    oy = origins[..., 1].ravel()
    ray_offsets = np.arange(n_rays)
    segs, circs = geometry.candidates(centres, worlds, reach)
    for (owner, idx), prims, kernel in (
        (segs, geometry.segments, ray_segment_distance),
        (circs, geometry.circles, ray_circle_distance),
    ):
        if len(idx) == 0:
            continue
        ray = (owner[:, None] * n_rays + ray_offsets).ravel()
        prim = np.repeat(prims.take(idx, axis=0), n_rays, axis=0)  # take: a faster row gather than prims[idx]
        t = kernel(ox[ray], oy[ray], dirs_x[ray], dirs_y[ray], *prim.T)
        np.minimum.at(out, ray, t)
    return out.reshape(n_robots, n_rays)


def cast_lone(geometry, segs, circs, origins, angles, max_range):
    """One robot's rays against the candidates ``segs`` and ``circs`` (indices into ``geometry``, e.g. its
    grid cell's, :meth:`Grid.cell_items`), on Python numbers: R ranges (m) as a list. ``origins``: R
    (x, y) pairs, m; ``angles``: (R,) rad.

    The float operations of :func:`ray_segment_distance` and :func:`ray_circle_distance`, in their
    order (directions from NumPy, as in the batch), each hit kept as ``np.minimum.at`` keeps it: the
    ranges :func:`cast_rays_batch` gives the robot (candidates from the grid), to the bit
    (twin-tested), without the dozens of NumPy calls a handful of pairs would cost.
    """
    max_range = float(max_range)
    if len(segs) == 0 and len(circs) == 0:
        return [max_range] * len(origins)
    segs, circs = geometry.segments[segs].tolist(), geometry.circles[circs].tolist()
    dirs = zip(np.cos(angles).tolist(), np.sin(angles).tolist())
    return [_lone_ray(ox, oy, dx, dy, segs, circs, max_range) for (ox, oy), (dx, dy) in zip(origins, dirs)]


def _lone_ray(ox, oy, dx, dy, segs, circs, best):
    """First hit (m) of the ray (o, d) on segments ``segs`` and circles ``circs`` (lists of rows), or
    ``best`` (the range): see :func:`cast_lone`."""
    for ax, ay, bx, by in segs:
        ex, ey, wx, wy = bx - ax, by - ay, ax - ox, ay - oy
        denom = dx * ey - dy * ex
        if denom != 0.0:
            t = (wx * ey - wy * ex) / denom
            if t >= 0.0:
                s = (wx * dy - wy * dx) / denom
                if s >= 0.0 and s <= 1.0 and not best < t:  # np.minimum keeps best only if smaller
                    best = t
    for cx, cy, r in circs:
        wx, wy = ox - cx, oy - cy
        c = wx * wx + wy * wy - r * r
        if c <= 0.0:  # inside
            t = 0.0
        else:
            b = dx * wx + dy * wy
            disc = b * b - c
            if not disc >= 0.0:  # a miss (NaN included): sqrt would give NaN
                continue
            t = -b - math.sqrt(disc)
            if not t >= 0.0:
                continue
        if not best < t:
            best = t
    return best


def fan_angles(n_beams, fov):
    """Beam angles relative to the heading, Webots order (rad, (n_beams,)).

    Beam i points at ``fov/2 - (i + 1/2) fov / n``: left to right; for a 360-degree
    fan index 0 points backwards, n/4 left, n/2 ahead, 3n/4 right.
    """
    # (n - 1 - 2i) fov / 2n: beam n-1-i is the exact negation of beam i.
    return (n_beams - 1 - 2 * np.arange(n_beams)) * (fov / (2.0 * n_beams))


def _arc_to_beams(lo, width, n_beams, fov):
    """Beam-index intervals covering arcs [lo, lo + width] (rad, relative to heading).

    Returns (start, count) pairs for the two candidate intervals of each arc
    (the arc and its copy one turn away), padded by one beam for float safety.
    """
    res = fov / n_beams
    per_turn = TWO_PI / res
    hi = lo + width
    u_start = (fov / 2.0 - hi) / res - 0.5
    u_start = u_start - per_turn * np.floor(u_start / per_turn)
    u_end = u_start + width / res
    u_start = np.concatenate([u_start, u_start - per_turn])
    u_end = np.concatenate([u_end, u_end - per_turn])
    first = np.minimum(np.maximum(np.ceil(u_start) - 1, 0), n_beams)
    last = np.minimum(np.maximum(np.floor(u_end) + 1, -1), n_beams - 1)
    return first.astype(np.int64), np.maximum(last - first + 1, 0).astype(np.int64)


def _expand(starts, counts):
    """Flattened ranges: (owner index per element, value per element)."""
    owner = np.repeat(np.arange(len(counts)), counts)
    ends = np.cumsum(counts)
    value = np.arange(ends[-1] if len(ends) else 0) - np.repeat(ends - counts - starts, counts)
    return owner, value


def cast_fan(geometry, origins, headings, n_beams, fov, max_range):
    """Lidar fans: ``n_beams`` evenly spaced beams per world (see :func:`fan_angles`).

    origins: (B, 2) m; headings: (B,) rad. Returns (B, n_beams) m, exact in
    float64, ``max_range`` for beams that hit nothing within range. A
    stateless call of :class:`FanCaster` (which a simulation keeps between steps).
    """
    return FanCaster(geometry, n_beams, fov, max_range, slack=0.0).cast(origins, headings)


class FanCaster:
    """Lidar fans of ``n_beams`` beams over one :class:`BatchGeometry`, cast step after step.

    ``cast(origins (B, 2), headings (B,))`` returns (B, n_beams) m, exact in float64.

    What does not change along a primitive's beams (its offset from the
    origin, the cross product in the segment test, the circle's power) is
    computed once per primitive; per (primitive, beam) pair only the terms of
    :func:`ray_segment_distance` and :func:`ray_circle_distance` that involve
    the beam remain, in the same order, so the results are the same to the bit.

    Candidates are the primitives within ``max_range + slack`` (m) of where
    each robot stood when its list was last gathered; a robot's list is
    gathered again once it has moved more than ``slack / 2`` from there. So
    they always include every primitive within range, with ``slack / 2`` to
    spare for rounding; the extra ones lie beyond the range and do not
    shorten a beam (unless one lies within rounding of ``max_range``). Most
    steps skip the scan.
    """

    def __init__(self, geometry, n_beams, fov, max_range, slack=0.05):
        self.geometry = geometry
        self.n_beams, self.fov, self.max_range, self.slack = int(n_beams), float(fov), float(max_range), slack
        self.angles = fan_angles(self.n_beams, self.fov)  # (n_beams,) relative to the heading
        self._centres = np.full((geometry.n_worlds, 2), np.inf)  # where each list was gathered
        self._lone_clear = False  # one robot, clear of every primitive: _cast_one serves it
        self._keep(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))

    def cast(self, origins, headings):
        """Ranges (B, n_beams) m of the fans at ``origins`` (B, 2) m with ``headings`` (B,) rad."""
        self._gather(origins)
        if self._lone_clear:
            return self._cast_one(origins[0, 0], origins[0, 1], headings[0])
        n_worlds, n_beams = len(origins), self.n_beams
        out = np.full(n_worlds * n_beams, self.max_range)
        w, s, wc, c = self._w, self._s, self._wc, self._c

        # Segments: the arc between the two endpoints' bearings (< pi wide).
        x, y = origins[:, 0], origins[:, 1]  # views: x[w] gathers 3x faster than origins[w, 0]
        ox, oy, hd = x[w], y[w], headings[w]
        a0 = np.arctan2(s[:, 1] - oy, s[:, 0] - ox) - hd
        delta = wrap_angle(np.arctan2(s[:, 3] - oy, s[:, 2] - ox) - hd - a0)
        seg_lo = np.where(delta < 0.0, a0 + delta, a0)

        # Circles: centre bearing +- asin(r / d); the whole fan if the origin is inside.
        cx, cy = c[:, 0] - x[wc], c[:, 1] - y[wc]
        dist = np.hypot(cx, cy)
        half = np.where(dist > c[:, 2], np.arcsin(np.minimum(c[:, 2] / np.maximum(dist, 1e-300), 1.0)), np.pi)

        # One expansion for both kinds, intervals ordered so that segments' pairs come first: each
        # interval's terms repeated along its beams (cheaper than gathering them pair by pair).
        starts, counts = _arc_to_beams(np.concatenate([seg_lo, np.arctan2(cy, cx) - headings[wc] - half]),
                                       np.concatenate([np.abs(delta), 2.0 * half]), n_beams, self.fov)
        starts, counts = starts[self._interval], counts[self._interval]
        ends = np.cumsum(counts)
        ray = np.arange(ends[-1] if len(ends) else 0) + np.repeat(self._interval_ray + starts - (ends - counts), counts)
        theta = headings[:, None] + self.angles  # (B, n_beams) world-frame beam angles
        dx, dy = np.cos(theta).ravel()[ray], np.sin(theta).ravel()[ray]
        n_segs = len(s)
        split = int(ends[2 * n_segs - 1]) if n_segs else 0
        terms = np.stack(_segment_terms(*self._edges, s[:, 0], s[:, 1], ox, oy))  # (5, S)
        terms = np.repeat(terms[:, self._interval_primitive[: 2 * n_segs]], counts[: 2 * n_segs], axis=1)
        circles = np.repeat(self._interval_primitive[2 * n_segs:] - n_segs, counts[2 * n_segs:])
        t = np.empty(len(ray))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t_seg, hit = _segment_hits(*terms, dx[:split], dy[:split])
            t[:split] = np.where(hit, t_seg, np.inf)
            t_circ, hit, inside = _fan_circles(self._r2, cx, cy, circles, dx[split:], dy[split:])
            t[split:] = np.where(inside, 0.0, np.where(hit, t_circ, np.inf))
        np.minimum.at(out, ray, t)
        return out.reshape(n_worlds, n_beams)

    def _cast_one(self, ox, oy, heading):
        """One fan, every candidate against every beam: (1, n_beams) m.

        For one robot the beam-interval bookkeeping costs more than the pairs it
        saves, so every (candidate, beam) pair is tested, by :func:`_segment_hits`
        and :func:`_fan_circles` on (candidate, beam) grids (the candidates' terms
        tiled along the beams when gathered: NumPy is twice as fast on equal shapes
        as on a column against a row). The beams outside a segment's interval miss
        it, so the ranges are the same to the bit, as long as the origin is clear of
        every primitive (``_lone_clear``): an origin on a segment's line makes its
        interval degenerate, one within rounding of a circle's edge may count as
        inside it here and outside there.
        """
        theta = heading + self.angles
        dx, dy = np.cos(theta), np.sin(theta)  # (n_beams,)
        (ex, ey, ax, ay), (r2, cx, cy) = self._tiles
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t, hit = _segment_hits(*_segment_terms(ex, ey, ax, ay, ox, oy), dx, dy)
            best = np.minimum.reduce(t, axis=0, where=hit, initial=self.max_range)
            t, hit, _ = _fan_circles(r2, cx - ox, cy - oy, ..., dx, dy)  # never inside: the origin is clear
            np.minimum(best, np.minimum.reduce(t, axis=0, where=hit, initial=np.inf), out=best)
        return best[None, :]

    def _gather(self, origins):
        """Renew the candidate lists of the robots that moved more than ``slack / 2`` since theirs were made."""
        if len(origins) == 1:  # one robot: the same test on Python numbers
            (x, y), (cx, cy) = origins[0].tolist(), self._centres[0].tolist()
            if np.hypot(x - cx, y - cy) <= 0.5 * self.slack:
                return
            moved = np.ones(1, dtype=bool)
        else:
            moved = ~(np.hypot(*(origins - self._centres).T) <= 0.5 * self.slack)  # (B,); True for a first call
            if not np.count_nonzero(moved):
                return
        g = self.geometry
        self._centres[moved] = origins[moved]
        segs, circs = g.near(self._centres, self.max_range + self.slack, moved)
        if not moved.all():
            segs = np.concatenate([self._segs[~moved[self._w]], segs])
            circs = np.concatenate([self._circs[~moved[self._wc]], circs])
        self._keep(segs, circs)
        if len(origins) == 1:  # one robot: may every pair be tested? (see _cast_one)
            (x, y), s, c = self._centres[0], self._s, self._c
            gap = min(point_segment_distance(x, y, s[:, 0], s[:, 1], s[:, 2], s[:, 3]).min(initial=np.inf),
                      (np.hypot(c[:, 0] - x, c[:, 1] - y) - c[:, 2]).min(initial=np.inf))
            self._lone_clear = bool(gap > 0.5 * self.slack + LONE_CLEARANCE)
            if self._lone_clear:  # _cast_one's (candidate, beam) grids of the candidates' terms
                def tile(v):
                    return np.repeat(v[:, None], self.n_beams, axis=1)

                self._tiles = (tuple(map(tile, (*self._edges, s[:, 0], s[:, 1]))),
                               tuple(map(tile, (self._r2, c[:, 0], c[:, 1]))))

    def _keep(self, segs, circs):
        """Make segments ``segs`` and circles ``circs`` (indices into the geometry) the candidates,
        with what stays the same until the next gathering: their worlds and constant terms."""
        g = self.geometry
        self._segs, self._circs = segs, circs
        self._w, self._s = g.segment_world[segs], g.segments[segs]
        self._wc, self._c = g.circle_world[circs], g.circles[circs]
        self._edges = (self._s[:, 2] - self._s[:, 0], self._s[:, 3] - self._s[:, 1])  # ex, ey
        self._r2 = self._c[:, 2] * self._c[:, 2]
        n_segs, n_prims = len(segs), len(segs) + len(circs)
        seg_rows, circ_rows = np.arange(n_segs), np.arange(n_segs, n_prims)  # each arc's two intervals
        self._interval = np.concatenate([seg_rows, seg_rows + n_prims, circ_rows, circ_rows + n_prims])
        self._interval_primitive = self._interval % n_prims if n_prims else self._interval
        self._interval_ray = (np.concatenate([self._w, self._wc]) * self.n_beams)[self._interval_primitive]


def _segment_terms(ex, ey, ax, ay, ox, oy):
    """The terms of :func:`ray_segment_distance` that do not involve the ray's direction, for segments
    from (ax, ay) along (ex, ey) = b - a seen from (ox, oy): (ex, ey, wx, wy, cross)."""
    wx, wy = ax - ox, ay - oy
    return ex, ey, wx, wy, wx * ey - wy * ex


def _segment_hits(ex, ey, wx, wy, cross, dx, dy):
    """:func:`ray_segment_distance` from the :func:`_segment_terms` of each pair's segment and its
    direction (dx, dy) (same operations, same order): (t, hit) per pair, the distance and whether it
    counts. Call under ``np.errstate(divide="ignore", invalid="ignore", over="ignore")``.
    """
    denom = dx * ey - dy * ex
    t = cross / denom
    u = (wx * dy - wy * dx) / denom
    # denom == 0 needs no test: it makes u infinite or NaN, which fails 0 <= u <= 1
    return t, (t >= 0.0) & (u >= 0.0) & (u <= 1.0)


def _fan_circles(r2, cx, cy, owner, dx, dy):
    """:func:`ray_circle_distance` with the per-circle terms hoisted (cx, cy: centre minus origin; r2: r * r):
    (t, hit, inside) per pair, the range being 0 where the origin is inside, else t where hit, else inf."""
    wx, wy = -cx, -cy
    power = wx * wx + wy * wy - r2
    wx, wy, power = wx[owner], wy[owner], power[owner]
    b = dx * wx + dy * wy
    t = -b - np.sqrt(b * b - power)
    return t, t >= 0.0, power <= 0.0  # a ray that misses (b * b < power) has t NaN, which fails t >= 0
