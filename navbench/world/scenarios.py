"""Named hand-built worlds. Each is a short function that returns geometry.

Coordinates: the inside of each room spans [0, width] x [0, height] (m); the
walls stand outside it.
"""

from __future__ import annotations

import numpy as np
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

from navbench.hints import did_you_mean
from navbench.world.geometry import FloorLine, World, WorldError, arena_walls

LINE_WIDTH = 0.015  #: m, narrower than the 20 mm between the outer ground sensors


def _stadium(cx, cy, straight, radius, n_arc=48):
    """A closed stadium loop (two straights joined by half circles), counter-clockwise.

    Starts at the beginning of the bottom straight, heading +x.
    """
    half = straight / 2.0
    a1 = np.linspace(-np.pi / 2, np.pi / 2, n_arc)
    a2 = np.linspace(np.pi / 2, 3 * np.pi / 2, n_arc)
    right = np.c_[cx + half + radius * np.cos(a1), cy + radius * np.sin(a1)]
    left = np.c_[cx - half + radius * np.cos(a2), cy + radius * np.sin(a2)]
    pts = np.vstack([[cx - half, cy - radius], right, left])
    return LineString(np.vstack([pts, pts[:1]]))


def _rounded_rectangle(xmin, ymin, xmax, ymax, r, n_arc=16):
    """A closed rounded-rectangle loop, counter-clockwise, starting mid left side heading -y."""
    corners = [(xmax - r, ymin + r, -np.pi / 2), (xmax - r, ymax - r, 0.0),
               (xmin + r, ymax - r, np.pi / 2), (xmin + r, ymin + r, np.pi)]
    pts = [(xmin, (ymin + ymax) / 2)]
    for x, y, a0 in corners[3:] + corners[:3]:
        a = np.linspace(a0, a0 + np.pi / 2, n_arc)
        pts.extend(zip(x + r * np.cos(a), y + r * np.sin(a)))
    pts.append(pts[0])
    return LineString(pts)


def empty_room():
    """The study's vacuum room: 5 m x 5 m, no clutter, start in the centre."""
    return World(walls=[arena_walls(5.0, 5.0)], start=(2.5, 2.5, 0.0), name="empty_room")


def line_track():
    """A 1.6 m x 1.0 m room with a closed black stadium loop (3.3 m) on a white floor."""
    track = _stadium(0.8, 0.5, 0.7, 0.3)
    return World(walls=[arena_walls(1.6, 1.0)], lines=[FloorLine(track, LINE_WIDTH, 0.0)],
                 start=(0.45, 0.2, 0.0), name="line_track")


def line_track_boxes():
    """``line_track`` with two boxes standing on the line, one on each straight."""
    base = line_track()
    boxes = [box(0.775, 0.175, 0.825, 0.225),
             affinity.rotate(box(0.76, 0.76, 0.84, 0.84), 20.0)]
    return World(walls=base.walls, obstacles=boxes, lines=base.lines, start=base.start,
                 name="line_track_boxes")


def epuck_line():
    """The 0.9 m x 0.9 m Webots ``e-puck_line`` world, approximated.

    The Webots line lives only in a floor texture; here it is a rounded
    rectangle through the Webots start pose. The three boxes stand at the
    Webots positions (shifted by +0.45 m: Webots centres the arena on 0).
    """
    track = _rounded_rectangle(0.275, 0.12, 0.665, 0.78, 0.12)
    red = box(0.617, 0.338, 0.667, 0.388)
    pink = affinity.rotate(box(0.443, 0.478, 0.523, 0.558), 3.822, use_radians=True)
    grey = affinity.rotate(box(0.174, 0.032, 0.224, 0.232), 13.726, use_radians=True)
    return World(walls=[arena_walls(0.9, 0.9)], obstacles=[red, pink, grey],
                 lines=[FloorLine(track, LINE_WIDTH, 0.0)], start=(0.275, 0.438, 1.5),
                 name="epuck_line")


def wall_room():
    """A 3 m x 2 m room with a wall block and a thin partition: inner and outer corners."""
    block = Polygon([(1.0, 0.0), (1.6, 0.0), (1.6, 0.8), (1.3, 0.8), (1.3, 0.5), (1.0, 0.5)])
    partition = box(2.2, 1.2, 2.25, 2.0)
    return World(walls=[arena_walls(3.0, 2.0), block, partition], start=(0.3, 1.0, np.pi / 2),
                 name="wall_room")


def dense():
    """A 3 m x 3 m room densely cluttered with a staggered grid of pillars and boxes."""
    obstacles, circles = [], []
    for j, y in enumerate(np.arange(0.3, 2.8, 0.33)):
        for i, x in enumerate(np.arange(0.3 + 0.165 * (j % 2), 2.8, 0.33)):
            if (i + j) % 3 == 0:
                circles.append((x, y, 0.085))
            else:
                obstacles.append(affinity.rotate(box(x - 0.09, y - 0.06, x + 0.09, y + 0.06), 30 * (i - j)))
    return World(walls=[arena_walls(3.0, 3.0)], obstacles=obstacles, circles=circles,
                 start=(0.15, 0.15, np.pi / 4), goal=(2.85, 2.85), name="dense")


def u_trap():
    """A 4 m x 4 m room; the goal lies inside a U-shaped obstacle opening away from the start."""
    u = Polygon([(2.0, 1.2), (3.0, 1.2), (3.0, 1.35), (2.15, 1.35), (2.15, 2.65),
                 (3.0, 2.65), (3.0, 2.8), (2.0, 2.8)])
    return World(walls=[arena_walls(4.0, 4.0)], obstacles=[u], start=(0.5, 2.0, 0.0),
                 goal=(2.5, 2.0), name="u_trap")


def enclosed_goal():
    """A 4 m x 4 m room; the goal lies inside a closed box, so it cannot be reached."""
    ring = box(2.4, 1.4, 3.6, 2.6).difference(box(2.45, 1.45, 3.55, 2.55))
    return World(walls=[arena_walls(4.0, 4.0)], obstacles=[ring], start=(0.5, 2.0, 0.0),
                 goal=(3.0, 2.0), name="enclosed_goal")


def circle_room():
    """A 2 m x 2 m room with five true circular pillars (exact circles in the engine)."""
    circles = [(0.5, 0.5, 0.1), (1.5, 0.5, 0.15), (1.0, 1.0, 0.2), (0.5, 1.5, 0.12), (1.5, 1.5, 0.08)]
    return World(walls=[arena_walls(2.0, 2.0)], circles=circles, start=(0.2, 1.0, 0.0),
                 goal=(1.8, 1.0), name="circle_room")


def bench_room():
    """The ir-sim benchmark's room: 5 m x 5 m with 30 obstacles (15 pillars, 15 boxes) on a 6 x 5 grid."""
    rng = np.random.default_rng(30)
    obstacles, circles = [], []
    for k in range(30):
        i, j = k % 6, k // 6
        x = (i + 0.5) * 5.0 / 6 + rng.uniform(-0.1, 0.1)
        y = (j + 0.5) * 1.0 + rng.uniform(-0.1, 0.1)
        if k % 2 == 0:
            circles.append((x, y, rng.uniform(0.08, 0.18)))
        else:
            w, h = rng.uniform(0.15, 0.35, size=2)
            obstacles.append(affinity.rotate(box(x - w / 2, y - h / 2, x + w / 2, y + h / 2), rng.uniform(0, 90)))
    return World(walls=[arena_walls(5.0, 5.0)], obstacles=obstacles, circles=circles,
                 start=(2.5, 3.0, 0.3), goal=(3.33, 4.0), name="bench_room")


SCENARIOS = {
    f.__name__: f
    for f in (empty_room, line_track, line_track_boxes, epuck_line, wall_room, dense, u_trap,
              enclosed_goal, circle_room, bench_room)
}


def scenario(name):
    """The named hand-built world; :class:`WorldError` with a suggestion for unknown names."""
    try:
        return SCENARIOS[name]()
    except KeyError:
        hint = did_you_mean(name, SCENARIOS)
        raise WorldError(f"unknown scenario {name!r}{hint} (see `navbench scenarios`)") from None


def describe():
    """(name, one-line description) of every scenario."""
    return [(name, f.__doc__.strip().splitlines()[0]) for name, f in SCENARIOS.items()]
