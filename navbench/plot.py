"""Drawing worlds with matplotlib (imported lazily; the engine stays headless)."""

from __future__ import annotations

import numpy as np

from navbench.world.epuck import BODY_RADIUS


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_world(world, ax, pose=None, robot=True):
    """Draw walls, obstacles, floor lines, the robot footprint at ``pose`` (default: the start;
    none if ``robot`` is False) and the goal on ``ax``."""
    from matplotlib.patches import Circle

    greys = {}  # floor lines by shade: one patch each
    for line in world.lines:
        mark = line.path.buffer(line.width / 2.0)
        greys.setdefault(str(float(np.clip(line.reflectance, 0.0, 1.0))), []).append(mark)
    for grey, marks in greys.items():
        _draw_polygons(ax, marks, grey, zorder=1)
    _draw_polygons(ax, world.walls, "0.35")
    _draw_polygons(ax, world.obstacles, "tab:brown")
    _draw_circles(ax, world.circles, "tab:brown")
    if robot:
        x, y, theta = world.start if pose is None else pose
        ax.add_patch(Circle((x, y), BODY_RADIUS, fc="tab:blue", ec="navy", alpha=0.8, zorder=3))
        ax.plot([x, x + 1.5 * BODY_RADIUS * np.cos(theta)], [y, y + 1.5 * BODY_RADIUS * np.sin(theta)],
                color="white", lw=1.2, zorder=4)
    if world.goal is not None:
        ax.plot(*world.goal, marker="*", color="tab:red", ms=14, mec="darkred", zorder=5)
    xmin, ymin, xmax, ymax = world.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw_polygons(ax, geoms, colour, zorder=2):
    """Fill polygons (and multipolygons) in one colour as one patch: one compound path, every ring
    oriented so that the non-zero fill rule fills overlaps and leaves holes (a patch per polygon drew
    the same picture, but a sweep's 20-panel figure of a furnished room spent 3.6 of its 9.8 s adding
    1,060 patches)."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path
    from shapely.geometry.polygon import orient

    polys = [orient(poly, 1.0) for geom in geoms for poly in getattr(geom, "geoms", [geom]) if not poly.is_empty]
    rings = [np.asarray(ring.coords) for poly in polys for ring in (poly.exterior, *poly.interiors)]
    if not rings:
        return
    codes = np.concatenate([[Path.MOVETO] + [Path.LINETO] * (len(r) - 2) + [Path.CLOSEPOLY] for r in rings])
    _add_fixed(ax, PathPatch(Path(np.concatenate(rings), codes), fc=colour, ec="none", zorder=zorder))


def _draw_circles(ax, circles, colour, zorder=2):
    """Fill and outline discs (x, y, r) m in one colour as one patch, as a patch each did."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    if len(circles):
        discs = Path.make_compound_path(*(Path.circle((x, y), r) for x, y, r in circles))
        _add_fixed(ax, PathPatch(discs, color=colour, zorder=zorder))


def _add_fixed(ax, patch):
    """``ax.add_patch`` without widening the data limits (:func:`draw_world` sets them to the world's
    bounds: measuring every patch's curves for limits cost a 20-panel figure 1.4 s)."""
    ax.add_artist(patch)


def save_world(world, path, title=None):
    """Write a PNG of ``world`` to ``path``."""
    plt = _pyplot()
    xmin, ymin, xmax, ymax = world.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-9)
    fig, ax = plt.subplots(figsize=(7, max(2.5, min(14, 7 * aspect))))
    try:
        draw_world(world, ax)
        ax.set_title(title or world.name)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)


def save_run(result, path):
    """Write a PNG of a run's path (from its recorded trajectory) on its world."""
    plt = _pyplot()
    world = result.episode.world
    xmin, ymin, xmax, ymax = world.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-9)
    fig, ax = plt.subplots(figsize=(7, max(2.5, min(14, 7 * aspect))))
    try:
        draw_world(world, ax)
        traj = result.trajectory
        ax.plot(traj[:, 1], traj[:, 2], color="tab:blue", lw=0.8, zorder=6)
        ax.plot(traj[-1, 1], traj[-1, 2], "o", color="navy", ms=4, zorder=7)
        m = result.metrics
        ax.set_title(f"{m['algorithm']} in {world.name}: {m['sim_time_s']:.0f} s, "
                     f"{m['path_length_m']:.1f} m, {m['collisions']} contacts")
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)


def save_trajectory(world, record, path):
    """Write a PNG of a sweep run record's trajectory over its world."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 7))
    try:
        draw_world(world, ax)
        traj = record.trajectory
        ax.plot(traj[:, 1], traj[:, 2], lw=0.8, color="tab:blue", zorder=6)
        ax.set_title(f"{record.row['algorithm']} in {record.row['condition']}, seed {record.row['seed']}")
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
