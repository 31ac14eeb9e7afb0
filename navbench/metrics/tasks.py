"""Task scores computed from a run's trajectory: line following and wall following.

Line following (worlds with a floor line; the first line is the track):

* ``laps``: net progress along the track, in laps, whichever way round the
  robot drives (its unwrapped projection, normalised by the track length);
* ``line_distance_m``: mean distance of the body centre from the line's centre
  line while following it (samples within ``follow_band`` of the line and
  away from any box standing on it);
* ``rejoin_fraction``: of the boxes standing on the line that the robot got
  past, the share after which it was back within 1 cm of the line before
  another 0.2 m of track.

Wall following, after the Webots robotbenchmark wall-following metric at the
e-puck's scale: the ideal path runs ``distance`` from the room's outline (the
free region bounded by the arena walls and what touches them), cut into 0.1 m
segments; each trajectory sample belongs to the segment it projects onto; a visited
segment scores ``max(0.2, 1 - mean distance / distance)``, an unvisited one 0;
``wall_score`` is their mean (segments are of equal length).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import box

FOLLOW_BAND = 0.03  #: m, a sample this close to the line counts as following it
REJOIN_TOLERANCE = 0.01  #: m
REJOIN_WINDOW = 0.2  #: m of track after a box
BOX_MARGIN = (0.1, 0.15)  #: m of track before and after a box excluded from the distance
WALL_DISTANCE = 0.07  #: m, body centre to wall: the middle of wall_follow's IR band
SEGMENT = 0.1  #: m


def _progress(path, xy):
    """(unwrapped progress in laps (T,), distance from the line (T,)) of points xy (T, 2)."""
    pts = shapely.points(xy)
    s = shapely.line_locate_point(path, pts, normalized=True)
    d = shapely.distance(path, pts)
    ds = np.diff(s)
    ds -= np.round(ds)  # crossing the loop's seam
    return np.concatenate([[0.0], np.cumsum(ds)]) + s[0], d


def line_scores(world, trajectory):
    """{laps, line_distance_m, rejoin_fraction} from a trajectory (T, 4) rows t, x, y, theta."""
    nan = {"laps": np.nan, "line_distance_m": np.nan, "rejoin_fraction": np.nan}
    if not world.lines or len(trajectory) < 2:
        return nan
    line = world.lines[0]
    path = line.path
    progress, dist = _progress(path, trajectory[:, 1:3])
    laps = float(abs(progress[-1] - progress[0]))
    mark = path.buffer(line.width / 2)
    length = path.length
    boxes = []
    for obstacle in world.obstacles:
        if obstacle.intersects(mark):
            on = shapely.line_locate_point(path, shapely.points(np.asarray(obstacle.exterior.coords)),
                                           normalized=True)
            boxes.append((on.min(), on.max()))
    wrapped = np.mod(progress, 1.0)
    near_box = np.zeros(len(progress), dtype=bool)
    for lo, hi in boxes:
        near_box |= (wrapped > lo - BOX_MARGIN[0] / length) & (wrapped < hi + BOX_MARGIN[1] / length)
    following = (dist < FOLLOW_BAND) & ~near_box
    rejoined, passed = 0, 0
    for lo, hi in boxes:
        start = progress[0] + ((hi - np.mod(progress[0], 1.0)) % 1.0)  # first time past the box's end
        after = progress >= start
        if not after.any():
            continue
        passed += 1
        window = after & (progress <= start + REJOIN_WINDOW / length)
        rejoined += bool((dist[window] < REJOIN_TOLERANCE).any())
    return {
        "laps": laps,
        "line_distance_m": float(dist[following].mean()) if following.any() else np.nan,
        "rejoin_fraction": rejoined / passed if passed else np.nan,
    }


def _room_outline(world):
    """The outline of the free region that contains the start (walls and what touches them)."""
    xmin, ymin, xmax, ymax = world.bounds
    free = box(xmin, ymin, xmax, ymax).difference(world.solid)
    parts = getattr(free, "geoms", [free])
    start = shapely.Point(world.start[:2])
    room = min(parts, key=lambda g: g.distance(start))
    return room


def wall_score(world, trajectory, distance=WALL_DISTANCE):
    """The robotbenchmark-style wall-following score in [0, 1] (NaN if no ideal path exists)."""
    if len(trajectory) == 0:
        return np.nan
    ideal = _room_outline(world).buffer(-distance, join_style="mitre")
    rings = [p.exterior for p in getattr(ideal, "geoms", [ideal]) if not p.is_empty]
    if not rings:
        return np.nan
    ring = max(rings, key=lambda r: r.length)
    n = max(1, int(ring.length / SEGMENT))
    pts = shapely.points(trajectory[:, 1:3])
    dist = shapely.distance(ring, pts)
    segment = np.minimum((shapely.line_locate_point(ring, pts, normalized=True) * n).astype(int), n - 1)
    scores = np.zeros(n)
    for k in range(n):
        mine = dist[segment == k]
        if len(mine):
            scores[k] = max(0.2, 1.0 - mine.mean() / distance)
    return float(scores.mean())

