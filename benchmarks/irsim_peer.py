"""The ir-sim side of the side-by-side speed benchmark.

:func:`measure` rebuilds a navbench :class:`~navbench.world.geometry.World` as
an ir-sim 2D environment (a YAML world file in a temporary directory, run
headless) and times ``env.step()`` with ``n_robots`` diff-drive e-puck-sized
robots, each carrying a noise-free 360-degree 2D lidar.

How the world maps onto ir-sim (which has no polygons with holes):

* a wall polygon with holes (the room's wall ring) becomes one ``linestring``
  obstacle per ring, exterior and holes: the same edges the lidar casts
  against; a wall polygon without holes, and every obstacle polygon, becomes
  a ``polygon`` obstacle with its own vertices;
* each ``world.circles`` row becomes a ``circle`` obstacle (ir-sim turns it
  into a 64-gon, shapely's default ``buffer``).

Every robot is driven on a small circle (``SPEED`` m/s, ``TURN`` rad/s, radius
0.05 m) around a free start, so it never collides, arrives or leaves its spot:
each step does the full kinematics, geometry-tree, lidar and collision work
for every robot. ir-sim's default ``collision_mode: stop`` is kept; a robot
that stopped anyway would skip its step, so :func:`measure` raises if one did.

Run ``python benchmarks/irsim_peer.py`` for 1 and 10 robots in ``bench_room``;
it prints one JSON object per line.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import statistics
import tempfile
import time

import numpy as np
import yaml

os.environ.setdefault("MPLBACKEND", "Agg")
with contextlib.redirect_stdout(io.StringIO()):  # ir-sim prints its backend probing on import
    import irsim

ROBOT_RADIUS = 0.0355  #: m, e-puck body
SPEED = 0.05  #: m/s, forward speed command of every robot
TURN = 1.0  #: rad/s, turn rate command (circle radius SPEED / TURN = 0.05 m)
GAP = 0.1  #: m, least clearance of a robot's swept disc from solids and other robots


def _swept_radius():
    """Radius (m) around a robot's start that its circling body stays inside."""
    return ROBOT_RADIUS + 2.0 * SPEED / TURN


def start_poses(world, n_robots, seed=0):
    """(n_robots, 3) start poses (x, y, theta) m, m, rad: world.start, then free random points.

    Every start has at least ``GAP`` m between its swept disc and any solid,
    and between swept discs of different robots.
    """
    rng = np.random.default_rng(seed)
    reach = _swept_radius()
    xmin, ymin, xmax, ymax = world.bounds
    poses = [tuple(world.start)]
    if world.clearance([world.start[:2]])[0] < reach + GAP:
        raise ValueError(f"world.start {world.start} is too close to a solid to circle there")
    for _ in range(100_000):
        if len(poses) == n_robots:
            return np.array(poses)
        x, y = rng.uniform([xmin, ymin], [xmax, ymax])
        if world.inside_solid([(x, y)])[0] or world.clearance([(x, y)])[0] < reach + GAP:
            continue
        if min(np.hypot(x - px, y - py) for px, py, _ in poses) < 2 * reach + GAP:
            continue
        poses.append((x, y, rng.uniform(-np.pi, np.pi)))
    raise ValueError(f"found only {len(poses)} free starts for {n_robots} robots")


def _polygon_obstacles(poly):
    """ir-sim obstacle entries (static) for one shapely polygon, metres."""
    rings = [poly.exterior, *poly.interiors]
    if len(rings) > 1:  # ir-sim polygons have no holes: keep the rings' edges as linestrings
        return [{"shape": {"name": "linestring", "vertices": [list(map(float, p[:2])) for p in r.coords]},
                 "state": [0, 0, 0]} for r in rings]
    c = poly.centroid
    verts = [[float(x - c.x), float(y - c.y)] for x, y in list(poly.exterior.coords)[:-1]]
    return [{"shape": {"name": "polygon", "vertices": verts}, "state": [float(c.x), float(c.y), 0]}]


def irsim_config(world, n_robots=1, dt=0.032, beams=180, lidar_range=1.5, seed=0):
    """The ir-sim YAML world (as a dict) for ``world`` with ``n_robots`` lidar robots.

    ``dt`` is the world step (s), ``beams`` the lidar's beam count over 2 pi rad,
    ``lidar_range`` its maximum range (m); the map is ``world.bounds``.
    """
    xmin, ymin, xmax, ymax = world.bounds
    lidar = {"name": "lidar2d", "range_min": 0.0, "range_max": float(lidar_range),
             "angle_range": float(2 * np.pi), "number": int(beams), "noise": False}
    robots = [{"kinematics": {"name": "diff"}, "shape": {"name": "circle", "radius": ROBOT_RADIUS},
               "state": [float(x), float(y), float(t)], "vel_max": [1.0, 4.0],
               "sensors": [dict(lidar)]}
              for x, y, t in start_poses(world, n_robots, seed)]
    obstacles = [o for poly in (*world.walls, *world.obstacles) for o in _polygon_obstacles(poly)]
    obstacles += [{"shape": {"name": "circle", "radius": float(r)}, "state": [float(x), float(y), 0]}
                  for x, y, r in world.circles]
    return {"world": {"width": xmax - xmin, "height": ymax - ymin,
                      "offset": [xmin, ymin], "step_time": float(dt), "collision_mode": "stop"},
            "robot": robots, "obstacle": obstacles}


def make_env(world, n_robots=1, dt=0.032, beams=180, lidar_range=1.5, seed=0):
    """A headless ir-sim environment for ``world`` (see :func:`irsim_config`)."""
    config = irsim_config(world, n_robots, dt, beams, lidar_range, seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"{world.name}.yaml")
        with open(path, "w") as f:
            yaml.safe_dump(config, f)
        return irsim.make(path, headless=True, log_level="WARNING", seed=seed)


def measure(world, n_robots=1, steps=300, dt=0.032, beams=180, lidar_range=1.5, repeats=3, warmup=20):
    """Time ir-sim's ``env.step()`` on ``world`` with ``n_robots`` lidar robots.

    After ``warmup`` untimed steps, runs ``repeats`` timed blocks of ``steps``
    steps each (``dt`` s of simulated time per step) and reports the median
    block: ``steps_per_s`` (env steps per wall second), ``robot_steps_per_s``
    (that times ``n_robots``), with ``n_robots``, ``dt`` (s), ``beams`` and
    ``irsim_version``. Raises RuntimeError if a robot stopped (collided).
    """
    env = make_env(world, n_robots, dt, beams, lidar_range)
    ids = [robot.id for robot in env.robot_list]
    action = [np.array([[SPEED], [TURN]])] * n_robots
    for _ in range(warmup):
        env.step(action, action_id=ids)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(action, action_id=ids)
        rates.append(steps / (time.perf_counter() - t0))
    stopped = [robot.name for robot in env.robot_list if robot.stop_flag or robot.collision]
    env.end(0)
    if stopped:
        raise RuntimeError(f"robots {stopped} collided and stopped stepping; the timing is unfair")
    rate = statistics.median(rates)
    return {"steps_per_s": rate, "robot_steps_per_s": rate * n_robots, "n_robots": n_robots,
            "dt": dt, "beams": beams, "irsim_version": irsim.__version__}


if __name__ == "__main__":
    from navbench.world.scenarios import scenario

    room = scenario("bench_room")
    for n in (1, 10):
        print(json.dumps(measure(room, n_robots=n)), flush=True)
