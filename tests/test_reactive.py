"""The reactive planners and the world-knowing planner reach goals (world seeds 1,000-1,999; 900 s limit, 300 s in rooms).

The full-size evidence is the goal reference (configs/goal.yaml); these are small samples of it,
each batched in one run.
"""

import numpy as np
import pytest

from navbench import random_world
from navbench.episode import Episode, run_episodes
from navbench.world.scenarios import scenario

LIMIT = 900.0
ROOM_LIMIT = 120.0  # every success in these rooms takes under 70 s (66 s at most, 2026-12-17); a miss runs
# to the limit and the whole lockstep batch with it: 900 s would cost minutes of the suite, 300 s cost 52 CPU-s
ROOM_SEEDS = range(1000, 1010)
FOREST_SEEDS = range(1000, 1008)
ROOM_METHODS = ("dwa", "vfh", "planner")


def rates(results):
    """(share reached, share of the successful runs with no contact, mean SPL)."""
    reached = np.array([r.metrics["success"] for r in results])
    clean = np.array([r.metrics["success"] and r.metrics["collisions"] == 0 for r in results])
    return reached.mean(), clean.sum() / max(1, reached.sum()), np.mean([r.metrics["spl"] for r in results])


def room_runs():
    """{method: results} of ROOM_METHODS in the rooms, one lockstep batch."""
    worlds = [random_world(s, size=(5.0, 5.0), clutter=0.1) for s in ROOM_SEEDS]
    results = run_episodes([Episode(name, w, seed=1, duration=ROOM_LIMIT, task="goal")
                            for name in ROOM_METHODS for w in worlds])
    return {name: results[i * len(worlds) : (i + 1) * len(worlds)] for i, name in enumerate(ROOM_METHODS)}


def test_room_goals_reached_mostly_clean_by_dwa_and_vfh_and_every_one_by_the_planner():
    """One test for the one batch: a module fixture shared by several tests is computed once per
    xdist worker that runs one of them (it cost the suite the batch twice, 30 s)."""
    runs = room_runs()
    for name in ("dwa", "vfh"):
        reached, clean_share, _ = rates(runs[name])
        assert reached >= 0.85, (name, reached)
        assert clean_share >= 0.9, (name, clean_share)
    reached, _, mean_spl = rates(runs["planner"])
    assert reached == 1.0, reached
    assert mean_spl >= 0.9, mean_spl


def test_the_planner_crosses_forests_of_both_densities_cleanly():
    worlds = [random_world(s, layout="forest", density=d) for d in (0.1, 0.15) for s in FOREST_SEEDS]
    results = run_episodes([Episode("planner", w, seed=1, duration=LIMIT, task="goal") for w in worlds])
    for k, density in enumerate((0.1, 0.15)):
        mine = results[k * len(FOREST_SEEDS) : (k + 1) * len(FOREST_SEEDS)]
        clean = np.mean([r.metrics["success"] and r.metrics["collisions"] == 0 for r in mine])
        assert clean >= 0.95, (density, clean)


def test_the_planner_flags_an_enclosed_goal_at_once_and_leaves_the_u_trap():
    enclosed, trap = run_episodes([Episode("planner", scenario(n), duration=LIMIT, task="goal")
                                   for n in ("enclosed_goal", "u_trap")])
    assert enclosed.metrics["failed_flag"] and not enclosed.metrics["success"]
    assert enclosed.metrics["sim_time_s"] < 0.1
    assert trap.metrics["success"] and trap.metrics["collisions"] == 0


def test_vfh_reaches_a_goal_with_an_obstacle_just_beyond_it():
    """VFH+'s active window ends at the goal: a box 6 cm behind the goal must not block its direction
    (with the full 0.5 m window the robot circled the goal and never reached it)."""
    from shapely.geometry import box

    from navbench.world.geometry import World, arena_walls

    world = World(walls=[arena_walls(1.0, 1.0)], obstacles=[box(0.66, 0.35, 0.76, 0.65)],
                  start=(0.2, 0.5, 0.0), goal=(0.6, 0.5))
    (result,) = run_episodes([Episode("vfh", world, seed=0, duration=30.0, task="goal")])
    assert result.metrics["success"] and result.metrics["collisions"] == 0
    assert result.metrics["time_to_goal_s"] < 10.0  # straight there (3.5 s), not after circling


def test_dwa_goes_round_a_box_face_on_without_touching_it():
    """A box square across the way to the goal: dwa used to close to its 3 cm margin, then graze on
    into the face (returns inside the margin were reached only to 5 mm under the body radius) and
    touch in 3 of these 6 runs; it must keep clear, turn and go round."""
    from shapely.geometry import box

    from navbench.world.geometry import World, arena_walls

    boxes = (box(0.7, 0.25, 0.8, 0.75), box(0.7, 0.2, 0.8, 0.62))
    worlds = [World(walls=[arena_walls(1.6, 1.0)], obstacles=[b], start=(0.2, 0.5, 0.0), goal=(1.3, 0.5))
              for b in boxes]
    results = run_episodes([Episode("dwa", w, seed=s, duration=40.0, task="goal") for w in worlds for s in (0, 1, 2)])
    for r in results:
        assert r.metrics["success"] and r.metrics["collisions"] == 0, (r.episode.seed, r.metrics["collisions"])
        assert r.metrics["time_to_goal_s"] < 25.0  # round the box (about 15 s), not stalled in front of it
