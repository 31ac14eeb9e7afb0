"""``bcd``: boustrophedon cellular decomposition, the coverage upper reference that knows the world.

Choset, "Coverage of known spaces: the boustrophedon cellular decomposition", Autonomous Robots 9
(2000). At reset, for each robot (it declares the ``known_world`` input, and steers on the true pose):

    F      <- the start's component of the room less every solid dilated by the body radius + margin
              (the body centre's free space; navbench.world.paths.dilated_solid)
    events <- the vertices of F's boundary where x is a local extremum and F lies beyond it
              (an obstacle's tip: the slice splits, IN; or merges, OUT)
    cells  <- F cut by the slice through every event (each cell is x-monotone); then neighbours
              merged wherever their union is still x-monotone, narrowest first
    lanes  <- in each cell, the slices x = x_F + inset + k * spacing, spacing = swath - overlap;
              a cell no lane falls in gets one through its middle
    tasks  <- every cell: its lanes up and down in turn, joined along the cell's boundary, begun
              at any of its four corner lane ends (first or last lane, bottom or top)
    order  <- the tour from the start through every task, shortest found (a travelling-salesman
              tour over the tasks' configurations): the nearest entry first, then 2-opt and
              or-opt moves on the transit lengths between every pair of lane ends
    passes <- the patches the ordered tours leave unswept (of the body's reach at the coverage
              stand-off from the solids), each at least ``edge_min_area``: the stretches of F's
              boundary within a body radius of them; then order again, cells and passes together
    path   <- start, then each task's path, joined by shortest paths in F
    plans are cached by (world hash, start, parameters): worlds repeat across seeds

Every step, pure pursuit (Coulter 1992) with an IR safety stop, as ``planner`` does:

    s      <- arc length of the path point nearest the robot, searched in a short window ahead
    target <- the path point at s + lookahead
    turn on the spot beyond ``turn_in_place``, else v = max_speed, w = kappa v
    ps0 or ps7 above ``stop_ir``:  v = 0                                   (safety stop)
    done   <- s within ``done_tolerance`` of the path's end

Deviations from Choset 2000, each with its reason:

* Only the split and merge events (an obstacle's tip) cut F; the other critical points (where a
  slice is born or dies at F's boundary) start or end a cell without a cut, as in Choset's paper.
  F's curved boundary is polygonised, so an event is a vertex (or a run of vertices at one x).
* Choset's cells are the decomposition's; neighbours whose union is still x-monotone are merged
  here (events of different obstacles a few mm apart left slivers, 44 of 165 cells in a 5 m room
  at clutter 0.1, each needing a lane of its own that re-swept its neighbours' ground: 123 m of
  401 m of lanes).
* Lanes sit on one global grid of slices so that two cells meeting at a cut do not each drive a
  lane along it (a lane per cell side doubled the lanes in clutter); a cell narrower than the
  spacing may hold no grid slice, and gets one through its middle.
* Choset orders cells by an exhaustive walk of the adjacency graph (depth first), each cell swept
  from where the walk enters it; here the order and each cell's starting corner are chosen together
  to keep the transitions short (in clutter a depth-first or greedy walk strands the robot at the
  far end of a cell and spends a third of the plan on transits). Transit lengths for ordering are
  those of shortest paths on the simplified transit space (:meth:`Router.distances`).
* The boundary passes are ours: lanes end on F's boundary but leave slivers between their ends
  where the boundary bulges between two slices, and strips along faces that lie between two grid
  slices; a pass along the stretches of F's boundary next to such patches sweeps them (a robot
  vacuum's edge cleaning), and only there: a pass round every ring drove mostly over ground the
  joins had swept (86 m of the 619 m plan of a 5 m room at clutter 0.1; targeted, 11 m). Patches
  under ``edge_min_area`` (20 cm^2) are left: passes to every patch of 4 cm^2 or more lengthen
  that plan from 391 to 437 m for 0.5 % more of the room, more than the hour allows.
* The swath is the body diameter less ``overlap`` (4 mm by default) so that tracking errors leave
  no gaps between lanes.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, Point, box

from navbench.algorithms.base import Controller, Params, param
from navbench.algorithms.common import unicycle_wheels
from navbench.algorithms.registry import register
from navbench.world.epuck import BODY_RADIUS

GRID = 1e-6  #: m, F's vertices are snapped to this grid so that events and cuts meet exactly
PROBE = 1e-5  #: m, how far beyond an extremum F is probed (is the free space on the far side?)
MIN_CELL_AREA = 1e-8  #: m^2, faces smaller than this (slivers of the cut) are dropped
CORE_INSET = 2e-4  #: m, an exact transition starts and ends this far inside F (off its boundary)
TRANSIT_INSET = 0.004  #: m, transitions are planned this far inside F, on F simplified by 3 mm
NEAREST_CORNERS = 48  #: corners of the transit space tried at each end of a transition
NEAREST = 4  #: candidates whose free-space path length is computed when no adjacent task is left
DIRECT = 1.5  #: m, pairs of points closer than this are tested for a straight transit (farther: via corners)
DETOUR = 3.0  #: transit estimate over the straight line where the transit space does not join two points
RING_ENTRIES = 8  #: points a pass round a whole ring may begin at
BRIDGE = 0.15  #: m, boundary stretches closer than this along a ring are driven as one
EDGE_PAD = 0.005  #: m, a boundary pass reaches this beyond the body radius of what it sweeps
MAX_PASSES = 50  #: rounds of 2-opt and or-opt at most (each stops early once nothing shortens the tour)
TOLERANCE = 1e-9  #: m, the least gain a move of the ordering must make
WINDOW = 24  #: path segments searched ahead of the robot's for its nearest point, each step
_CACHE_SIZE = 64  #: plans kept
_plans = OrderedDict()


@dataclass(frozen=True)
class BCDParams(Params):
    margin: float = param(0.01, "m", "ours", "clearance added to the body radius when planning (below the "
                          "coverage metric's 2 cm stand-off, so that the lanes reach its edge)", low=0.0, high=0.1)
    overlap: float = param(0.004, "m", "ours", "swath overlap: lanes are the body diameter less this apart",
                           low=0.0, high=0.05)
    boundary_pass: bool = param(True, "-", "ours", "drive along the free space's boundary where the lanes leave "
                                "patches unswept")
    edge_standoff: float = param(0.02, "m", "ours", "boundary passes sweep what the lanes leave of the body's reach "
                                 "at this distance from the solids (the coverage metric's stand-off)", low=0.0, high=0.1)
    edge_min_area: float = param(0.002, "m^2", "ours", "unswept patches smaller than this get no boundary pass "
                                 "(a pass to each costs more time than the area is worth)",
                                 low=0.0, high=1.0)
    lookahead: float = param(0.03, "m", "ours", "pure pursuit's look-ahead distance along the path",
                             low=0.005, high=0.5)
    max_speed: float = param(0.1256, "m/s", "ours", "forward speed", low=0.0, low_open=True, high=0.1256)
    max_turn: float = param(4.5, "rad/s", "ours", "yaw rate of a turn on the spot", low=0.0, low_open=True,
                            high=4.8)
    turn_in_place: float = param(0.4, "rad", "ours", "target bearing beyond which the robot turns on the spot "
                                 "(0.8 let pure pursuit arc into the boundary at hairpins: 9 contacts in 3 runs, 3 at 0.4)",
                                 low=0.0, high=np.pi)
    stop_ir: float = param(1000.0, "raw", "ours", "safety stop: ps0 or ps7 above this (about 1.2 cm)",
                           low=67.0, high=4095.0)
    done_tolerance: float = param(0.02, "m", "ours", "done once the tracked point is this close to the path's end",
                                  low=0.0, low_open=True, high=1.0)


def free_space(world, clearance):
    """The start's component (the nearest if the start is in none) of the body centre's free space:
    the world's bounding box less every solid dilated by ``clearance`` (m), snapped to :data:`GRID`;
    an empty Polygon if nothing is free."""
    from navbench.world.paths import dilated_solid

    xmin, ymin, xmax, ymax = world.bounds
    free = box(xmin, ymin, xmax, ymax).difference(dilated_solid(world, clearance))
    parts = [p for p in shapely.get_parts(shapely.set_precision(free, GRID)) if p.area > 0]
    if not parts:
        return shapely.Polygon()
    start = Point(world.start[:2])
    return min(parts, key=lambda p: p.distance(start))


def split_events(space):
    """x (E,) and the vertices (list of (n, 2)) of each split or merge event of ``space``: a run of
    boundary vertices at one x that is a local extremum of x along its ring, with ``space`` beyond it."""
    xs, runs = [], []
    for ring in (space.exterior, *space.interiors):
        xy = np.asarray(ring.coords)[:-1]
        x = xy[:, 0]
        first = np.flatnonzero(x != np.roll(x, 1))  # where each run of equal x begins
        if len(first) < 2:
            continue
        last = (np.roll(first, -1) - 1) % len(x)
        before, after = x[first - 1], x[(last + 1) % len(x)]
        for f, l, b, a in zip(first, last, before, after):
            side = -1.0 if (b > x[f] and a > x[f]) else 1.0 if (b < x[f] and a < x[f]) else 0.0
            if side == 0.0:
                continue
            run = xy[np.arange(f, f + (l - f) % len(x) + 1) % len(x)]
            probe = run.mean(axis=0) + (side * PROBE, 0.0)
            if space.contains(Point(probe)):
                xs.append(x[f])
                runs.append(run)
    return np.array(xs), runs


def decompose(space):
    """The boustrophedon cells of ``space`` (list of Polygon, each x-monotone).

    ``space`` is cut into vertical strips at every split or merge event's x; within a strip each
    piece is x-monotone. Pieces of neighbouring strips are one cell where their slices on the strip
    boundary match one to one (no event there between them): the slice's connectivity is unchanged.
    """
    xs, _ = split_events(space)
    xmin, ymin, xmax, ymax = space.bounds
    edges = np.unique(np.r_[xmin, xs, xmax])
    strips = _strips(space, edges, ymin - 1.0, ymax + 1.0)
    pieces = [[g for g in shapely.get_parts(strip) if g.geom_type == "Polygon" and g.area > MIN_CELL_AREA]
              for strip in strips]
    parent = {}

    def root(key):
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    for k in range(len(pieces) - 1):
        x = edges[k + 1]
        line = LineString([(x, ymin - 1.0), (x, ymax + 1.0)])
        left = [_slice(g, line) for g in pieces[k]]
        right = [_slice(g, line) for g in pieces[k + 1]]
        touch = np.array([[a is not None and b is not None and min(a[1], b[1]) - max(a[0], b[0]) > GRID
                           for b in right] for a in left]).reshape(len(left), len(right))
        for i, j in zip(*np.nonzero(touch)):
            if touch[i].sum() == 1 and touch[:, j].sum() == 1:
                parent[root((k + 1, j))] = root((k, i))
    groups = {}
    for k, strip in enumerate(pieces):
        for i, g in enumerate(strip):
            groups.setdefault(root((k, i)), []).append(g)
    cells = [shapely.union_all(g) for g in groups.values()]
    return [part for cell in cells for part in shapely.get_parts(cell) if part.geom_type == "Polygon"]


def merge_cells(cells):
    """Cells (list of Polygon) with neighbours merged wherever their union is still x-monotone: the
    narrowest cell first, into the neighbour it shares the longest cut with, in rounds until no
    pair merges. Fewer cells: fewer transitions, and no sliver (events a few mm apart) that would
    need a lane of its own."""
    cells = list(cells)
    tree = shapely.STRtree(cells)
    near = {i: set() for i in range(len(cells))}
    for i, j in zip(*tree.query(cells, predicate="touches")):
        if i != j:
            near[int(i)].add(int(j))
    alive = set(range(len(cells)))
    version = [0] * len(cells)  # bumped when a cell grows: what is remembered of it is then stale
    shared_memo, refused = {}, set()  # (i, version, j, version) -> shared boundary (m); unions not x-monotone

    def shared_length(i, j):
        key = (i, version[i], j, version[j])
        if key not in shared_memo:
            shared_memo[key] = cells[i].boundary.intersection(cells[j].boundary).length
        return shared_memo[key]

    merged = True
    while merged:
        merged = False
        for i in sorted(alive, key=lambda k: (_width(cells[k]), k)):
            if i not in alive:
                continue
            shared = {j: shared_length(i, j) for j in near[i]}
            for j in sorted((j for j in shared if shared[j] > GRID), key=lambda j: (-shared[j], j)):
                if (i, version[i], j, version[j]) in refused:
                    continue
                union = shapely.set_precision(cells[i].union(cells[j]), GRID)
                if not (union.geom_type == "Polygon" and _x_monotone(union)):
                    refused.add((i, version[i], j, version[j]))
                    continue
                cells[i], version[i] = union, version[i] + 1
                near[i] = (near[i] | near.pop(j)) - {i, j}
                for k in near[i]:
                    near[k].discard(j)
                    near[k].add(i)
                alive.discard(j)
                merged = True
                break
    return [cells[i] for i in sorted(alive)]


def _width(cell):
    x0, _, x1, _ = cell.bounds
    return x1 - x0


def _x_monotone(polygon):
    """True if every vertical line meets ``polygon`` in one interval at most: no holes, and x turns
    round only twice along the exterior (runs of equal x taken as one)."""
    if polygon.interiors:
        return False
    dx = np.diff(np.asarray(polygon.exterior.coords)[:, 0])
    sign = np.sign(dx[np.abs(dx) > 1e-12])
    return len(sign) > 0 and np.count_nonzero(sign != np.roll(sign, 1)) <= 2


def _strips(geom, edges, ylo, yhi):
    """``geom`` between each pair of consecutive ``edges`` (x, m), by bisection: each cut halves the
    geometry the next ones work on."""
    if len(edges) == 2:
        return [geom]
    mid = len(edges) // 2
    halves = [geom.intersection(box(edges[a], ylo, edges[b], yhi)) for a, b in ((0, mid), (mid, -1))]
    return _strips(halves[0], edges[:mid + 1], ylo, yhi) + _strips(halves[1], edges[mid:], ylo, yhi)


def _slice(piece, line):
    """(ymin, ymax) of where ``piece`` meets the vertical ``line`` along a segment, else None."""
    meet = piece.intersection(line)
    if meet.is_empty or meet.length <= GRID:
        return None
    y = shapely.get_coordinates(meet)[:, 1]
    return y.min(), y.max()


def cell_lanes(cell, grid_x, inset):
    """The lanes of an x-monotone cell, (L, 2, 2) bottom and top ends, left to right: the slices at
    ``grid_x`` (m) in [x0, x1) (each grid slice belongs to one of two cells that meet on it), moved
    ``inset`` (m) off its edges, or one through its middle; each ended ``inset`` short of the
    boundary."""
    x0, y0, x1, y1 = cell.bounds
    xs = np.unique(np.clip(grid_x[(grid_x >= x0) & (grid_x < x1)], x0 + inset, x1 - inset))
    if len(xs) == 0:
        xs = np.array([0.5 * (x0 + x1)])
    lo, hi = _slice_spans(cell.exterior, xs)
    cut = np.minimum(inset, 0.25 * (hi - lo))
    lanes = np.stack([np.c_[xs, lo + cut], np.c_[xs, hi - cut]], axis=1)
    return lanes[hi - lo > 0]


def _slice_spans(ring, xs):
    """(lo, hi), each (L,): the least and greatest y (m) where the vertical lines at xs (L,) meet
    ``ring`` (the exterior of an x-monotone cell: one interval each); NaN where a line misses it."""
    xy = np.asarray(ring.coords)
    a, b = xy[:-1], xy[1:]
    dx = b[:, 0] - a[:, 0]
    meets = (np.minimum(a[:, 0], b[:, 0]) <= xs[:, None]) & (xs[:, None] <= np.maximum(a[:, 0], b[:, 0]))
    t = np.clip((xs[:, None] - a[:, 0]) / np.where(dx == 0, 1.0, dx), 0.0, 1.0)  # (L, E)
    y = a[:, 1] + t * (b[:, 1] - a[:, 1])
    vertical = meets & (dx == 0)  # a vertical edge on the line: both its ends
    ys = np.concatenate([np.where(meets, y, np.nan), np.where(vertical, b[:, 1], np.nan)], axis=1)
    missed = ~np.any(np.isfinite(ys), axis=1)
    ys[missed, 0] = 0.0  # (reported as NaN below, without a warning)
    lo, hi = np.nanmin(ys, axis=1), np.nanmax(ys, axis=1)
    lo[missed], hi[missed] = np.nan, np.nan
    return lo, hi


def along_ring(line, a, b):
    """Points (K, 2) from ``a`` to ``b`` (on or near the ring) along the shorter way round the ring
    ``line`` (a :class:`RingLine`)."""
    total = line.length
    sa, sb = line.project(a, b)
    forward = (sb - sa) % total
    if forward <= total - forward:
        spans = [(sa, sb)] if sb >= sa else [(sa, total), (0.0, sb)]
    else:
        spans = [(sa, sb)] if sb <= sa else [(sa, 0.0), (total, sb)]
    return np.vstack([a, *(line.substring(u, v) for u, v in spans), b])


class RingLine:
    """A ring as a LineString, with what :func:`shapely.ops.substring` computes on each call done
    once: the vertices' arc lengths (m) summed the same way, so that :meth:`substring` returns the
    same points, bit for bit, for a fraction of the cost (a cell's tours cut its ring once per lane)."""

    def __init__(self, ring):
        self.line = LineString(ring.coords)
        self.length = self.line.length
        coords = list(self.line.coords)
        self.vertices = np.array(coords[:-1]).reshape(-1, 2)  # each segment's first vertex
        along, at = [], 0
        for p1, p2 in zip(coords, coords[1:]):
            along.append(at)
            at += ((p2[0] - p1[0]) ** 2 + (p2[1] - p1[1]) ** 2) ** 0.5
        self.along = np.array(along, dtype=float)  # m, arc length at each first vertex

    def project(self, *points):
        """The arc lengths (m, Python floats) of the ring points nearest each point (2,)."""
        return [float(s) for s in shapely.line_locate_point(self.line, shapely.points(np.array(points)))]

    def substring(self, start, end):
        """Points (K, 2) of ``shapely.ops.substring(line, start, end)`` for arc lengths in [0, length]."""
        if start == end:
            return shapely.get_coordinates(self.line.interpolate(start))
        if start >= self.length and end >= self.length:
            return shapely.get_coordinates(self.line.interpolate(self.length))
        ends = shapely.get_coordinates(shapely.line_interpolate_point(self.line, [start, end]))
        lo, hi = min(start, end), max(start, end)
        inside = self.vertices[(lo < self.along) & (self.along < hi)]
        if start > end:
            return np.vstack([ends[0], inside[::-1], ends[1]])
        return np.vstack([ends[0], inside, ends[1]])


class CellTask:
    """A cell's lanes, driven up and down in turn and joined along the cell's boundary.

    Its points (4, 2) are the first lane's bottom and top and the last lane's bottom and top; a
    configuration is the point the tour begins at, and it ends at :meth:`exit_of` that one."""

    def __init__(self, cell, lanes):
        self.shape = cell
        self.lanes = lanes
        self.points = np.array([lanes[0, 0], lanes[0, 1], lanes[-1, 0], lanes[-1, 1]])
        self.configs = [0, 1, 2, 3]
        self.ring = RingLine(cell.exterior)
        self._tours = {}

    def exit_of(self, entry):
        """The point (index into :attr:`points`) the tour from point ``entry`` ends at."""
        up_last = (entry % 2 == 0) == (len(self.lanes) % 2 == 1)
        return (2 if entry < 2 else 0) + int(up_last)

    def length(self, entry):
        return _length(self.tour(entry))

    def tour(self, entry):
        """Points (K, 2) of the tour from point ``entry``; from the last lane, the reverse of a tour
        from the first lane (the same joins, driven backwards)."""
        if entry >= 2:
            return self.tour(next(e for e in (0, 1) if self.exit_of(e) == entry))[::-1]
        if entry not in self._tours:
            up, parts = entry == 0, []
            for lane in self.lanes:
                seg = lane if up else lane[::-1]
                if parts:
                    parts.append(along_ring(self.ring, parts[-1][-1], seg[0])[1:-1])
                parts.append(seg)
                up = not up
            self._tours[entry] = np.vstack(parts)
        return self._tours[entry]


class EdgeTask:
    """A boundary pass along a stretch (K, 2) of F's boundary, either way; or round a whole ring
    (``closed``), from any of :data:`RING_ENTRIES` points along it."""

    def __init__(self, points, closed=False):
        self.stretch = points
        self.closed = closed
        if closed:
            line = LineString(points)
            s = np.linspace(0.0, line.length, RING_ENTRIES, endpoint=False)
            self.at = s
            self.points = shapely.get_coordinates(line.interpolate(s))
            self.configs = list(range(RING_ENTRIES))
        else:
            self.points = points[[0, -1]]
            self.configs = [0, 1]

    def exit_of(self, entry):
        return entry if self.closed else 1 - entry

    def length(self, entry):
        return _length(self.stretch)

    def tour(self, entry):
        if not self.closed:
            return self.stretch if entry == 0 else self.stretch[::-1]
        line, s = LineString(self.stretch), self.at[entry]
        return np.vstack([shapely.get_coordinates(shapely.ops.substring(line, s, line.length)),
                          shapely.get_coordinates(shapely.ops.substring(line, 0.0, s))])


def edge_tasks(space, tours, p):
    """The boundary passes (:class:`EdgeTask`) that sweep what ``tours`` (list of (K, 2)) leave of
    the body's reach at ``edge_standoff`` from the solids: F eroded by ``edge_standoff - margin``,
    dilated by the body radius. Each missed patch of at least ``edge_min_area`` gets the stretches
    of F's boundary within a body radius of it; stretches closer than :data:`BRIDGE` along a ring
    are joined, and a ring that is nearly all stretches is driven round whole."""
    slack = max(p.edge_standoff - p.margin, 0.0)
    target = space.buffer(-slack, quad_segs=4).buffer(BODY_RADIUS, quad_segs=8)
    swept = shapely.MultiLineString(tours).buffer(BODY_RADIUS, quad_segs=8)
    missed = [g for g in shapely.get_parts(target.difference(swept)) if g.area >= p.edge_min_area]
    if not missed:
        return []
    reach = shapely.union_all(missed).buffer(BODY_RADIUS + EDGE_PAD, quad_segs=4)
    shapely.prepare(reach)
    tasks = []
    for ring in (space.exterior, *space.interiors):
        line = LineString(ring.coords)
        if not reach.intersects(line):
            continue
        pieces = [g for g in shapely.get_parts(line.intersection(reach)) if g.geom_type == "LineString"]
        spans = _merge_spans(sorted((line.project(Point(g.coords[0])), line.project(Point(g.coords[-1])))
                                    for g in pieces), line.length)
        for a, b in spans:
            if b - a >= line.length - BRIDGE:
                tasks.append(EdgeTask(np.asarray(line.coords), closed=True))
                break
            tasks.append(EdgeTask(_along(line, a, b)))
    return tasks


def _merge_spans(spans, total):
    """Arc-length spans [a, b] (m) along a ring of length ``total``, those less than :data:`BRIDGE`
    apart joined (round the ring's seam too; b may then exceed ``total``)."""
    merged = []
    for a, b in spans:
        if b < a:  # a piece across the ring's seam
            a, b = a, b + total
        if merged and a - merged[-1][1] < BRIDGE:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    if len(merged) > 1 and merged[0][0] + total - merged[-1][1] < BRIDGE:
        merged[0] = [merged[-1][0], merged[0][1] + total]
        merged.pop()
    return merged


def _along(line, a, b):
    """Points (K, 2) of ``line`` (a closed ring) from arc length a to b (b up to a + its length)."""
    total = line.length
    if b <= total:
        return shapely.get_coordinates(shapely.ops.substring(line, a, b))
    return _dedupe(np.vstack([shapely.get_coordinates(shapely.ops.substring(line, a, total)),
                              shapely.get_coordinates(shapely.ops.substring(line, 0.0, b - total))]))


def coverage_path(world, start_xy, p):
    """The coverage path (K, 2) m from ``start_xy``; just the start if nothing is free."""
    start = np.asarray(start_xy, dtype=float)
    space = free_space(world, BODY_RADIUS + p.margin)
    if space.is_empty:
        return start[None, :]
    spacing = 2 * BODY_RADIUS - p.overlap
    inset = min(1e-3, spacing / 4)
    xmin, _, xmax, _ = space.bounds
    grid_x = xmin + inset + spacing * np.arange(int((xmax - xmin - 2 * inset) / spacing) + 2)
    grid_x = np.minimum(grid_x, xmax - inset)
    cells = [CellTask(c, lanes) for c in merge_cells(decompose(space)) if len(lanes := cell_lanes(c, grid_x, inset))]
    router = Router(world, space, p.margin)
    path = [start[None, :]]
    lead_in = _lead_in(world, space, start, p)
    if len(lead_in):
        path.append(lead_in)
    here = path[-1][-1]
    order, known = plan_order(cells, here, router)
    if p.boundary_pass:
        for task, c in order:  # keep each cell's joins (the passes depend on them), either way round
            task.configs = sorted({c, task.exit_of(c)})
        tasks = cells + edge_tasks(space, [task.tour(c) for task, c in order], p)
        order, _ = plan_order(tasks, here, router, known)
    for task, c in order:
        tour = task.tour(c)
        path += [router.route(here, tour[0]), tour]
        here = tour[-1]
    return _dedupe(np.vstack(path))


def _lead_in(world, space, start, p):
    """Points (K, 2) from the start into ``space`` (none when it is already there)."""
    from navbench.algorithms.planner import plan

    if space.distance(Point(start)) <= GRID:
        return np.zeros((0, 2))
    inside = np.asarray(shapely.get_coordinates(shapely.ops.nearest_points(space, Point(start))[0])[0])
    waypoints = plan(world, start, inside, p.margin)
    return np.vstack([start, inside]) if waypoints is None else waypoints


def plan_order(tasks, here, router, known=None):
    """([(task, configuration)] in the order a tour from ``here`` drives them, the (P, P) transit
    lengths between ``here`` and every task's points, in order): :func:`order_tours` on those
    (:meth:`Router.distances`; ``known``, those of a tour with the same first tasks, are reused)."""
    if not tasks:
        return [], np.zeros((1, 1))
    points = np.vstack([here[None, :], *(t.points for t in tasks)])
    first = np.cumsum([1] + [len(t.points) for t in tasks])[:-1]  # index of each task's point 0
    width = max(len(t.configs) for t in tasks)
    entry, exit_, length, reverse = (np.zeros((len(tasks), width), dtype=dtype)
                                     for dtype in (np.int64, np.int64, float, np.int64))
    for i, t in enumerate(tasks):
        configs = [t.configs[k % len(t.configs)] for k in range(width)]  # padded by repeating
        entry[i] = first[i] + np.array(configs)
        exit_[i] = first[i] + np.array([t.exit_of(c) for c in configs])
        length[i] = [t.length(c) for c in configs]
        reverse[i] = [t.configs.index(t.exit_of(c)) for c in configs]
    cost = router.distances(points, known)
    seq, cfg = order_tours(0, cost, entry, exit_, length, reverse)
    return [(tasks[t], tasks[t].configs[c % len(tasks[t].configs)]) for t, c in zip(seq, cfg)], cost


def order_tours(first, cost, entry, exit_, length, reverse):
    """The order and configuration of T tasks that a tour from point ``first`` drives, shortest found.

    ``cost`` (P, P) symmetric: transition lengths (m) between points; task t in configuration c
    starts at point ``entry[t, c]``, ends at ``exit_[t, c]`` and drives ``length[t, c]`` (m);
    ``reverse[t, c]`` is the configuration that drives it backwards (entry and exit swapped). The
    nearest entry first (greedy), then 2-opt (reverse a run of tasks) and or-opt (move a run of up
    to three tasks, either way round; one task in any configuration) until neither shortens the
    tour, at most :data:`MAX_PASSES` times. Returns (seq (T,) task indices, cfg (T,) configurations).
    """
    n = len(entry)
    seq, cfg, here, left = [], [], first, np.ones(n, dtype=bool)
    for _ in range(n):
        score = np.where(left[:, None], cost[here, entry] + length, np.inf)
        t, c = np.unravel_index(np.argmin(score), score.shape)
        seq.append(t)
        cfg.append(c)
        left[t], here = False, exit_[t, c]
    seq, cfg = np.array(seq, dtype=np.int64), np.array(cfg, dtype=np.int64)
    for _ in range(MAX_PASSES):
        moved = _two_opt(first, cost, entry, exit_, reverse, seq, cfg)
        moved = _or_opt(first, cost, entry, exit_, length, reverse, seq, cfg) or moved
        if not moved:
            break
    return seq, cfg


def tour_cost(first, cost, entry, exit_, length, seq, cfg):
    """The length (m) of the tour ``seq``, ``cfg`` from point ``first``: transitions and tasks."""
    e, x = entry[seq, cfg], exit_[seq, cfg]
    return float(cost[np.r_[first, x[:-1]], e].sum() + length[seq, cfg].sum())


def _two_opt(first, cost, entry, exit_, reverse, seq, cfg):
    """For each position i, reverse the run i..j that shortens the tour most (in place); True if any did."""
    moved, n = False, len(seq)
    e, x = entry[seq, cfg], exit_[seq, cfg]
    for i in range(n):
        before = first if i == 0 else x[i - 1]
        tail_old, tail_new = np.zeros(n - i), np.zeros(n - i)  # to the entry after task j (none after the last)
        tail_old[:-1] = cost[x[i:-1], e[i + 1:]]
        tail_new[:-1] = cost[e[i], e[i + 1:]]
        gain = cost[before, e[i]] + tail_old - cost[before, x[i:]] - tail_new
        k = int(np.argmax(gain))
        if gain[k] > TOLERANCE:
            run = slice(i, i + k + 1)
            s, c = seq[run][::-1].copy(), cfg[run][::-1].copy()
            seq[run], cfg[run] = s, reverse[s, c]
            e, x = entry[seq, cfg], exit_[seq, cfg]
            moved = True
    return moved


def _or_opt(first, cost, entry, exit_, length, reverse, seq, cfg):
    """Move runs of 1-3 tasks to where they shorten the tour most (a run either way round, a single
    task in any configuration), in place; True if any moved."""
    moved, n = False, len(seq)
    e, x = entry[seq, cfg], exit_[seq, cfg]
    for m in (1, 2, 3):
        for i in range(n - m + 1):
            run_s, run_c = seq[i:i + m].copy(), cfg[i:i + m].copy()
            before = first if i == 0 else x[i - 1]
            saved = cost[before, e[i]] + _run_cost(cost, entry, exit_, length, run_s, run_c)
            if i + m < n:
                saved += cost[x[i + m - 1], e[i + m]] - cost[before, e[i + m]]
            keep = np.concatenate([np.arange(i), np.arange(i + m, n)])
            prev = np.concatenate([[first], x[keep]])  # slot k: after the k-th remaining task
            nxt = np.concatenate([e[keep], [0]])  # the entry after slot k (none after the last)
            base = cost[prev, nxt]
            base[-1] = 0.0
            if m == 1:  # one task: every configuration at every slot at once
                t = run_s[0]
                out = cost[exit_[t][None, :], nxt[:, None]]
                out[-1] = 0.0
                added = cost[prev[:, None], entry[t][None, :]] + length[t][None, :] - base[:, None] + out
                k, c = np.unravel_index(np.argmin(added), added.shape)
                best = (k, run_s, np.array([c])) if saved - added[k, c] > TOLERANCE else None
            else:
                best, best_gain = None, TOLERANCE
                for vs, vc in ((run_s, run_c), (run_s[::-1], reverse[run_s[::-1], run_c[::-1]])):
                    out = cost[exit_[vs[-1], vc[-1]], nxt]
                    out[-1] = 0.0
                    added = (cost[prev, entry[vs[0], vc[0]]] + _run_cost(cost, entry, exit_, length, vs, vc)
                             - base + out)
                    k = int(np.argmin(added))
                    if saved - added[k] > best_gain:
                        best, best_gain = (k, vs, vc), saved - added[k]
            if best is not None:
                k, vs, vc = best
                rest_s, rest_c = seq[keep], cfg[keep]
                seq[:] = np.concatenate([rest_s[:k], vs, rest_s[k:]])
                cfg[:] = np.concatenate([rest_c[:k], vc, rest_c[k:]])
                e, x = entry[seq, cfg], exit_[seq, cfg]
                moved = True
    return moved


def _run_cost(cost, entry, exit_, length, s, c):
    """Length (m) of a run of tasks ``s`` in configurations ``c``: the tasks and the transitions between them."""
    return float(length[s, c].sum() + cost[exit_[s[:-1], c[:-1]], entry[s[1:], c[1:]]].sum())


class Router:
    """Collision-free paths between points of F: the reduced visibility graph
    (:class:`navbench.world.paths.Component`) of F shrunk by :data:`TRANSIT_INSET` and simplified
    (far fewer corners than F's polygonised arcs, still inside F), queried from and to the
    :data:`NEAREST_CORNERS` corners nearest each end; the exact query of F where those fail."""

    def __init__(self, world, space, margin):
        from navbench.world.paths import Component

        self.world, self.space, self.margin = world, space, margin
        shapely.prepare(space)
        inner = space.buffer(-TRANSIT_INSET, quad_segs=2).simplify(TRANSIT_INSET - 1e-3)
        self.parts = [Component(g) for g in shapely.get_parts(inner) if g.area > 0]
        self._exact = None
        self._graphs = {}  # id(part) -> its visibility graph as COO, built once
        self._between = {}  # id(part) -> (N, N) shortest path lengths between its corners
        self._leg_memo = {}  # (id(part), point bytes) -> its nearest corners and the lines to them

    def route(self, a, b):
        """Points (K, 2) from a to b (both in F): the straight segment if it stays in F."""
        if np.hypot(*(b - a)) < GRID or self.space.covers(LineString([a, b])):
            return np.vstack([a, b])
        ends = [self._entry(a), self._entry(b)]
        if ends[0][0] is ends[1][0] and ends[0][0] is not None:
            inner = self._query(ends[0][0], ends[0][1], ends[1][1])
            if inner is not None:
                return _dedupe(np.vstack([a, inner, b]))
        return self._exact_route(a, b)

    def distances(self, points, known=None):
        """(P, P) symmetric transit lengths (m) between points (P, 2) of F, for ordering tasks: in the
        transit space, the straight line where it is in view (pairs closer than :data:`DIRECT`),
        else the shortest way through its corners (:data:`NEAREST_CORNERS` in view of each end);
        plus the steps between each point and the transit space. Between points the transit space
        does not join, :data:`DETOUR` times the straight line (:meth:`route` finds the real way).
        ``known``: the (Q, Q) lengths between the first Q points, from an earlier call (kept)."""
        n_known = 0 if known is None else len(known)
        straight = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
        out = np.full(straight.shape, np.inf)
        ends = [self._entry(xy) for xy in points]
        for part in self.parts:
            idx = np.array([i for i, (c, _) in enumerate(ends) if c is part], dtype=np.int64)
            if len(idx):
                inside = np.array([ends[i][1] for i in idx])
                step = np.hypot(*(inside - points[idx]).T)
                lengths = self._part_distances(part, inside, idx >= n_known)
                out[np.ix_(idx, idx)] = lengths + step[:, None] + step[None, :]
        out = np.where(np.isfinite(out), np.maximum(out, straight), DETOUR * straight)
        np.fill_diagonal(out, 0.0)
        if n_known:
            out[:n_known, :n_known] = known
        return out

    def _part_distances(self, part, q, fresh):
        """(M, M) lengths (m) of the shortest paths between points q (M, 2) of one transit component;
        only pairs with a ``fresh`` (M,) point are computed (the others are left inf), and only
        fresh points' lines to the corners are tested (the others' are remembered from earlier calls)."""
        straight = np.hypot(*(q[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
        corners = part.corners
        if len(corners) == 0:  # convex: every pair in view
            return straight
        q = self._nudged_in(part, q)
        near, legs = self._legs(part, q, fresh)
        between = self._corner_distances(part)
        rows = np.flatnonzero(fresh)  # the other pairs are known
        via = np.full((len(rows), len(corners)), np.inf)  # fresh point -> every corner
        for j in range(near.shape[1]):
            via = np.minimum(via, legs[rows, j, None] + between[near[rows, j]])
        sub = np.full((len(rows), len(q)), np.inf)  # fresh point -> every point, through corners
        for j in range(near.shape[1]):
            sub = np.minimum(sub, via[:, near[:, j]] + legs[None, :, j])
        out = np.full(straight.shape, np.inf)
        out[rows] = sub
        out = np.minimum(out, out.T)
        i, j = np.nonzero(np.triu(straight < DIRECT, 1) & (fresh[:, None] | fresh[None, :]))
        view = part.visible(q[i], q[j])
        out[i[view], j[view]] = straight[i[view], j[view]]
        return np.minimum(out, out.T)

    def _legs(self, part, q, fresh):
        """The corners nearest each point q (M, 2) (M, k) and the lengths of the lines to them (M, k),
        inf where out of view; tested for ``fresh`` points, remembered for the others."""
        corners = part.corners
        k = min(NEAREST_CORNERS, len(corners))
        near = np.zeros((len(q), k), dtype=np.int64)
        legs = np.zeros((len(q), k))
        new = np.array([f or (id(part), q[i].tobytes()) not in self._leg_memo for i, f in enumerate(fresh)])
        if np.any(new):
            qn = q[new]
            nearest = np.argsort(np.hypot(*(qn[:, None, :] - corners[None, :, :]).transpose(2, 0, 1)), axis=1,
                                 kind="stable")[:, :k]
            length = np.hypot(*(corners[nearest] - qn[:, None, :]).transpose(2, 0, 1))
            seen = part.visible(np.repeat(qn, k, axis=0), corners[nearest].reshape(-1, 2)).reshape(length.shape)
            near[new], legs[new] = nearest, np.where(seen, length, np.inf)
            for i, row in zip(np.flatnonzero(new), range(len(qn))):
                self._leg_memo[(id(part), q[i].tobytes())] = (nearest[row].copy(), legs[i].copy())
        for i in np.flatnonzero(~new):
            near[i], legs[i] = self._leg_memo[(id(part), q[i].tobytes())]
        return near, legs

    def _corner_distances(self, part):
        """(N, N) shortest path lengths (m) between the corners of a transit component, computed once."""
        from scipy.sparse import csgraph

        if id(part) not in self._between:
            self._between[id(part)] = csgraph.shortest_path(part.graph, method="D", directed=False)
        return self._between[id(part)]

    @staticmethod
    def _nudged_in(part, q):
        """Points q (M, 2), those on the component's boundary moved 10 um inside (so that a line
        along a straight stretch of boundary counts as in view)."""
        on_edge = np.flatnonzero(~shapely.contains_properly(part.part, shapely.points(q)))
        if len(on_edge):
            inner = part.part.buffer(-1e-5, quad_segs=1)
            q = q.copy()
            q[on_edge] = shapely.get_coordinates(shapely.shortest_line(shapely.points(q[on_edge]), inner))[1::2]
        return q

    def _entry(self, xy):
        """(component, point): the part of the shrunk space nearest ``xy`` and its nearest point."""
        p = Point(xy)
        best = min(self.parts, key=lambda c: c.part.distance(p), default=None)
        if best is None or best.part.distance(p) > 2 * TRANSIT_INSET:
            return None, None
        if best.part.covers(p):
            return best, np.asarray(xy, dtype=float)
        return best, shapely.get_coordinates(shapely.ops.nearest_points(best.part, p)[0])[0]

    def _query(self, part, a, b):
        """The shortest path (K, 2) from a to b in ``part`` through the corners near each end, or None."""
        from scipy import sparse
        from scipy.sparse import csgraph

        corners = part.corners
        if _visible(part, a[None, :], b[None, :])[0]:
            return np.vstack([a, b])
        if len(corners) == 0:
            return None
        near_a, near_b = (np.argsort(np.hypot(*(corners - p).T))[:NEAREST_CORNERS] for p in (a, b))
        near_a = near_a[_visible(part, np.broadcast_to(a, (len(near_a), 2)), corners[near_a])]
        near_b = near_b[_visible(part, corners[near_b], np.broadcast_to(b, (len(near_b), 2)))]
        if len(near_a) == 0 or len(near_b) == 0:
            return None
        n = len(corners)
        g = self._graphs.get(id(part))
        if g is None:
            g = self._graphs[id(part)] = sparse.coo_matrix(part.graph)
        rows = np.concatenate([g.row, np.full(len(near_a), n), near_b])
        cols = np.concatenate([g.col, near_a, np.full(len(near_b), n + 1)])
        lengths = np.concatenate([g.data, np.hypot(*(corners[near_a] - a).T) + 1e-12,
                                  np.hypot(*(corners[near_b] - b).T) + 1e-12])
        graph = sparse.csr_matrix((lengths, (rows, cols)), shape=(n + 2, n + 2))
        dist, pred = csgraph.dijkstra(graph, directed=True, indices=n, return_predecessors=True)
        if not np.isfinite(dist[n + 1]):
            return None
        chain = [pred[n + 1]]
        while chain[-1] != n:
            chain.append(pred[chain[-1]])
        return np.vstack([a, corners[chain[-2::-1]], b])

    def _exact_route(self, a, b):
        """The exact shortest path in F between a and b moved off F's boundary (slow: every corner of
        F's polygonised arcs); else the planner's path in the world (``margin`` halved down to 0)."""
        from navbench.algorithms.planner import plan
        from navbench.world.paths import Component

        if self._exact is None:
            self._exact = Component(self.space)
            self._core = self.space.buffer(-CORE_INSET)
            shapely.prepare(self._core)
        inner_a, inner_b = self._off_boundary(a), self._off_boundary(b)
        length, waypoints = self._exact.path(tuple(inner_a), tuple(inner_b), GRID)
        if np.isfinite(length):
            return _dedupe(np.vstack([a, waypoints, b]))
        waypoints = plan(self.world, a, b, self.margin)
        return np.vstack([a, b]) if waypoints is None else _dedupe(np.vstack([a, waypoints, b]))

    def _off_boundary(self, xy):
        """``xy``, or the nearest point :data:`CORE_INSET` inside F where it is closer to F's boundary."""
        p = Point(xy)
        if self._core.covers(p) or self._core.is_empty:
            return np.asarray(xy, dtype=float)
        return shapely.get_coordinates(shapely.ops.nearest_points(self._core, p)[0])[0]


def _visible(part, a, b):
    """(M,) bool: segments a (M, 2) to b (M, 2), shortened by 1e-7 m at both ends (off the corners they
    start at), run through the interior of the component ``part``."""
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)
    step = (np.minimum(1e-7, length / 4) / length)[:, None] * d
    return shapely.contains_properly(part.part, shapely.linestrings(np.stack([a + step, b - step], axis=1)))


def _length(points):
    return float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0


def _dedupe(points):
    keep = np.r_[True, np.hypot(*np.diff(points, axis=0).T) > 1e-9]
    return points[keep]


def cached_path(world, start_xy, p):
    """:func:`coverage_path`, cached by (world hash, start, parameters)."""
    key = (world.hash, tuple(float(v) for v in start_xy[:2]), tuple(sorted(p.to_dict().items())))
    if key not in _plans:
        _plans[key] = coverage_path(world, start_xy[:2], p)
        while len(_plans) > _CACHE_SIZE:
            _plans.popitem(last=False)
    _plans.move_to_end(key)
    return _plans[key]


@register
class BCD(Controller):
    name = "bcd"
    description = "knows the world: boustrophedon cells of the free space, lanes one swath apart, pure pursuit"
    sensors = frozenset({"ir"})
    inputs = frozenset({"known_world"})
    task = "coverage"
    reports_done = True
    Params = BCDParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        paths = [cached_path(w, obs["pose"][b, :2], self.params) for b, w in enumerate(obs["known_world"])]
        self.tracker = PathTracker(paths, 2 * self.params.lookahead)
        self.done = self.tracker.finished(self.params.done_tolerance)

    def act(self, obs):
        p = self.params
        pose = obs["pose"]
        progress = self.tracker.advance(pose[:, :2])
        target = self.tracker.point_at(progress + p.lookahead)
        dx, dy = target[:, 0] - pose[:, 0], target[:, 1] - pose[:, 1]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        x_t, y_t = c * dx + s * dy, -s * dx + c * dy
        bearing = np.arctan2(y_t, x_t)
        curvature = 2 * y_t / np.maximum(x_t**2 + y_t**2, 1e-12)
        turn = np.abs(bearing) > p.turn_in_place
        v = np.where(turn, 0.0, p.max_speed)
        w = np.where(turn, np.sign(bearing) * p.max_turn, curvature * p.max_speed)
        blocked = np.maximum(obs["ir"][:, 0], obs["ir"][:, 7]) > p.stop_ir
        self.done = self.tracker.finished(p.done_tolerance)
        v = np.where(blocked | self.done, 0.0, v)
        w = np.where(self.done, 0.0, w)
        return unicycle_wheels(v, w), np.zeros(len(pose), dtype=bool)


class PathTracker:
    """B paths padded to one (B, K, 2) array, and each robot's progress along its own (m)."""

    def __init__(self, paths, reach):
        self.reach = reach  # m, the furthest the progress may jump in one step
        k = max(2, max(len(path) for path in paths))
        self.points = np.array([np.vstack([path, np.repeat(path[-1:], k - len(path), axis=0)]) for path in paths])
        legs = np.hypot(*np.diff(self.points, axis=1).transpose(2, 0, 1))  # (B, K-1)
        self.along = np.concatenate([np.zeros((len(paths), 1)), np.cumsum(legs, axis=1)], axis=1)  # (B, K)
        self.total = self.along[:, -1].copy()
        offset = (np.arange(len(paths)) * (self.total.max() + 1.0))[:, None]
        self._offset = offset[:, 0]
        self._flat = (self.along + offset).ravel()  # sorted: one searchsorted finds every robot's segment
        self.progress = np.zeros(len(paths))
        self.segment = np.zeros(len(paths), dtype=np.int64)
        self._rows = np.arange(len(paths))[:, None]
        self._window = np.arange(WINDOW)[None, :]

    def finished(self, tolerance):
        """(B,) bool: progress within ``tolerance`` (m) of the path's end."""
        return self.progress >= self.total - tolerance

    def advance(self, xy):
        """Move each robot's progress to the path point nearest ``xy`` (B, 2) among the next
        :data:`WINDOW` segments and at most ``reach`` further along (never backwards); returns the
        progress (B,) m."""
        k = self.points.shape[1]
        idx = np.minimum(self.segment[:, None] + self._window, k - 2)  # (B, W)
        a, b = self.points[self._rows, idx], self.points[self._rows, idx + 1]
        ab = b - a
        length2 = np.maximum((ab**2).sum(axis=2), 1e-18)
        t = np.clip(((xy[:, None, :] - a) * ab).sum(axis=2) / length2, 0.0, 1.0)
        d = np.hypot(*(xy[:, None, :] - a - t[:, :, None] * ab).transpose(2, 0, 1))
        s = self.along[self._rows, idx] + t * np.sqrt(length2)
        ahead = (s >= self.progress[:, None] - 1e-9) & (s <= self.progress[:, None] + self.reach)
        d = np.where(ahead, d, np.inf)  # never backwards, nor onto a later lane that passes close by
        best = np.argmin(d, axis=1)
        rows = self._rows[:, 0]
        self.progress = np.maximum(s[rows, best], self.progress)
        self.segment = idx[rows, best]
        return self.progress

    def point_at(self, s):
        """The path point (B, 2) at arc length s (B,) m (the path's end beyond it)."""
        k = self.points.shape[1]
        s = np.minimum(s, self.total)
        flat = np.searchsorted(self._flat, s + self._offset, side="right") - 1
        rows = self._rows[:, 0]
        i = np.clip(flat - rows * k, 0, k - 2)
        a, b = self.points[rows, i], self.points[rows, i + 1]
        span = np.maximum(self.along[rows, i + 1] - self.along[rows, i], 1e-12)
        t = np.clip((s - self.along[rows, i]) / span, 0.0, 1.0)
        return a + t[:, None] * (b - a)
