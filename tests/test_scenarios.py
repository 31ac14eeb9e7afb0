"""The named scenario worlds are what their names promise."""

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from navbench import WorldError
from navbench.world.epuck import BODY_RADIUS
from navbench.world.generate import largest_component, reachable_grid
from navbench.world.scenarios import SCENARIOS, describe, scenario

REQUIRED = {"empty_room", "line_track", "line_track_boxes", "epuck_line", "wall_room", "dense",
            "u_trap", "enclosed_goal"}


def test_required_scenarios_exist():
    assert REQUIRED <= set(SCENARIOS)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_start_is_free_and_inside(name):
    world = scenario(name)
    assert world.clearance([world.start[:2]])[0] > BODY_RADIUS
    xmin, ymin, xmax, ymax = world.bounds
    assert xmin < world.start[0] < xmax and ymin < world.start[1] < ymax


def component_label(world, point):
    xmin, ymin, xmax, ymax = world.bounds
    free, x0, y0, res = reachable_grid(world, (xmin, ymin, xmax, ymax), BODY_RADIUS, 0.01)
    labels, _, _ = largest_component(free)
    return labels[int(round((point[1] - y0) / res)), int(round((point[0] - x0) / res))]


def test_empty_room_is_the_study_vacuum_room():
    world = scenario("empty_room")
    assert world.bounds == pytest.approx((-0.05, -0.05, 5.05, 5.05))
    assert world.solid.area == pytest.approx(5.1**2 - 25.0)


def test_u_trap_hides_the_goal_behind_a_u_opening_away_from_the_start():
    world = scenario("u_trap")
    (u,) = world.obstacles
    goal, start = Point(world.goal), Point(world.start[:2])
    assert u.convex_hull.contains(goal) and not u.contains(goal)
    assert LineString([start, goal]).intersects(u)  # the straight path is blocked
    opening = u.convex_hull.difference(u).centroid
    assert np.hypot(opening.x - start.x, opening.y - start.y) > np.hypot(u.centroid.x - start.x,
                                                                           u.centroid.y - start.y)
    assert component_label(world, world.goal) == component_label(world, world.start) > 0


def test_enclosed_goal_is_unreachable():
    world = scenario("enclosed_goal")
    assert component_label(world, world.start) > 0
    assert component_label(world, world.goal) != component_label(world, world.start)


@pytest.mark.parametrize("name", ["line_track", "line_track_boxes", "epuck_line"])
def test_line_worlds_start_on_a_closed_line(name):
    world = scenario(name)
    (line,) = world.lines
    assert line.path.is_ring
    assert line.path.distance(Point(world.start[:2])) < 1e-9
    assert line.width < 0.02  # narrow enough for the outer ground sensors to straddle


def test_boxes_stand_on_the_line():
    world = scenario("line_track_boxes")
    mark = world.lines[0].path.buffer(world.lines[0].width / 2)
    assert len(world.obstacles) >= 2
    assert all(box.intersects(mark) for box in world.obstacles)


def test_wall_room_has_inner_and_outer_corners():
    world = scenario("wall_room")
    block = world.walls[1]
    assert not block.equals(block.convex_hull)  # a reflex (inner) corner
    assert len(block.exterior.coords) - 1 >= 6


def test_dense_is_dense():
    world = scenario("dense")
    inside = 9.0
    area = sum(o.area for o in world.obstacles) + np.pi * np.sum(world.circles[:, 2] ** 2)
    assert area / inside > 0.15
    assert component_label(world, world.goal) == component_label(world, world.start) > 0


def test_unknown_scenario_suggests_a_name():
    with pytest.raises(WorldError, match="did you mean 'u_trap'"):
        scenario("u_trp")


def test_every_scenario_is_described():
    names = [name for name, _ in describe()]
    assert names == list(SCENARIOS)
    assert all(text for _, text in describe())


def test_bench_room_is_the_irsim_benchmark_room():
    """5 m x 5 m with 30 separate obstacles, the goal reachable from the start."""
    world = scenario("bench_room")
    assert len(world.obstacles) + len(world.circles) == 30
    assert world.bounds[2] - world.bounds[0] == pytest.approx(5.1)  # 5 m inside, 0.05 m walls
    parts = list(world.obstacles) + [Point(x, y).buffer(r) for x, y, r in world.circles]
    assert all(not a.intersects(b) for i, a in enumerate(parts) for b in parts[i + 1:])
    assert component_label(world, world.start[:2]) == component_label(world, world.goal) > 0
