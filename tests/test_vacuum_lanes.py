"""snake_lanes and spiral_rect: complete lanes and legs, obstacles gone round, on odometry only."""

import numpy as np
import pytest

from navbench.algorithms import registry
from navbench.algorithms.vacuum import ALIGN, AROUND, LANE, LEAVE, SHIFT
from navbench.episode import Episode, _sensor_config, run_episodes
from navbench.world.epuck import BODY_RADIUS, WHEEL_RADIUS
from navbench.world.generate import random_world
from navbench.world.geometry import World, arena_walls, thin_wall
from navbench.world.noise import Streams
from navbench.world.raycast import wrap_angle
from navbench.world.scenarios import scenario
from navbench.world.sim import Simulation
from tests.twins import blind_twin, observation

ONLINE = ("snake_lanes", "spiral_rect")


@pytest.mark.parametrize("name", ONLINE)
def test_online_methods_never_read_the_true_pose(name):
    """The same wheel speeds, step by step, when obs["pose"] is NaN (they steer on odometry and IR)."""
    world = random_world(1100, size=(2.0, 2.0), clutter=0.15)
    seen = blind_twin(name, world)
    assert seen.state.tolist() != [0]  # it got past its first state


def test_spiral_rect_leaves_spent_spirals_blind_to_the_pose_and_to_its_batch_mates():
    """With min_gain(_walls) 1 nearly every loop is spent: the runs to new spirals (random turns at obstacles)
    steer on odometry and IR only, and a run is the same alone and in a batch."""
    world = random_world(1101, size=(2.0, 2.0), clutter=0.15)
    eager = {"min_gain": 1.0, "min_gain_walls": 1.0}
    seen = blind_twin("spiral_rect", world, params=eager)
    assert seen.run[0] < seen.odometer[0]  # a spiral was spent (the run's distance restarted)
    mine = Episode("spiral_rect", world, params=eager, seed=2, duration=40.0)
    mates = [Episode("spiral_rect", random_world(1102, size=(2.0, 2.0), clutter=0.1), params=eager,
                     seed=3, duration=30.0),
             Episode("spiral_rect", world, params=eager, seed=1, duration=50.0)]  # one controller
    alone = run_episodes([mine])[0]
    together = run_episodes([mates[0], mine, mates[1]])[1]
    np.testing.assert_array_equal(alone.trajectory, together.trajectory)
    assert alone.metrics["coverage"] == together.metrics["coverage"]


DURATION = 240.0


@pytest.fixture(scope="module")
def short_runs():
    """4 minutes of each method in the empty room and a cluttered room, in one batch."""
    worlds = {"empty": scenario("empty_room"), "clutter": random_world(1200, size=(5.0, 5.0), clutter=0.1)}
    episodes = [Episode(name, w, duration=DURATION) for name in ONLINE for w in worlds.values()]
    runs = run_episodes(episodes)
    return {(name, key): run for (name, key), run in zip([(n, k) for n in ONLINE for k in worlds], runs)}


@pytest.mark.parametrize("name,room", [
    ("snake_lanes", "empty"), ("spiral_rect", "empty"), ("snake_lanes", "clutter"),
    ("spiral_rect", "clutter"),
])
def test_lanes_and_legs_cover_new_ground_without_retracing(short_runs, name, room):
    """Within 4 minutes nearly all of the ground driven over is new (no strip retraced) in the empty
    room, and most of it in a cluttered room (the old spiral_rect covered 1.5-5 % of such rooms in an
    hour). Measured: empty 0.89-0.95 of the straight-drive bound (spiral_rect's turns cost time)."""
    m = short_runs[name, room].metrics
    area = 4.96**2  # about the coverable area
    bound = (2 * BODY_RADIUS * 5.0 * WHEEL_RADIUS * DURATION + np.pi * BODY_RADIUS**2) / area  # straight, full speed
    assert m["coverage"] >= (0.85 if room == "empty" else 0.45) * bound, (m["coverage"], bound)
    assert m["redundancy"] < (0.05 if room == "empty" else 0.6), m["redundancy"]


def _lane_end_state(lane_driven_m):
    """snake_lanes' state one step after its lane (along +h0, the wall far beyond by the lane ends seen) is
    blocked by a boundary 1 cm ahead, ``lane_driven_m`` m after the lane began."""
    world = World(walls=[arena_walls(1.0, 1.0)], start=(0.95, 0.5, 0.0), name="facing a wall")
    controller = registry.get("snake_lanes")({})
    with Simulation([world], seeds=[0], sensors=_sensor_config(controller, True)) as sim:
        obs = observation(sim.observe(), sim, False)
        controller.reset(obs, Streams([(world.hash, None, 0)]))
        controller.state[:] = LANE
        controller.h0[:] = obs["odometry"][:, 2]
        controller.origin[:] = obs["odometry"][:, :2]
        controller.extent[:] = [[np.nan, 10.0]]  # the lanes so far ended 10 m on: this is short of the wall
        controller.lane_u0[:] = -lane_driven_m
        controller.act(obs)
        return int(controller.state[0])


def test_snake_lanes_shifts_when_a_lane_is_blocked_at_its_start():
    """A lane blocked well short of the wall goes round the obstacle, but not when it is blocked within a lane
    width of its start: that is the boundary it just left (after going round failed), and going round again
    followed it straight back, retracing one strip along a wall for the rest of the run (measured before the
    fix, tuning rooms 102, 106, 107, 111 at clutter 0.1: coverage frozen at 0.06-0.19 from minute 10-25 on)."""
    assert _lane_end_state(1.0) == AROUND
    assert _lane_end_state(0.0) == SHIFT


def _thin_plate_ahead():
    """A 2 cm plate's end straight ahead of the start: between ps0 and ps7, no IR sees it head-on."""
    return World(walls=[arena_walls(1.5, 1.0)], obstacles=[thin_wall([(0.6, 0.5), (1.2, 0.5)], width=0.02)],
                 start=(0.3, 0.5, 0.0), name="thin plate ahead")


def test_snake_lanes_bump_in_a_run_alone_and_in_a_batch():
    """The seek drives into the plate's end unseen; the bump (on its own odometry) ends it and the lanes start:
    the robot leaves the plate (it stayed pinned at x 0.563 m for the whole run before), and the run is the
    same alone and beside a batch-mate in another world."""
    mine = Episode("snake_lanes", _thin_plate_ahead(), seed=0, duration=20.0, physics="hybrid")
    mate = Episode("snake_lanes", random_world(1103, size=(2.0, 2.0), clutter=0.15), seed=1, duration=15.0,
                   physics="hybrid")
    alone = run_episodes([mine])[0]
    together = run_episodes([mate, mine])[1]
    np.testing.assert_array_equal(alone.trajectory, together.trajectory)
    y = alone.trajectory[:, 2]
    assert y.max() - y.min() > 0.3, (y.min(), y.max())


def test_snake_lanes_backs_off_an_obstacle_its_ir_misses():
    """A lane driving head-on at the 2 cm end of a thin plate: ps0/ps7 (and every other IR) miss it, and
    before the bump rule the robot pushed against it for the rest of the run (tuning rooms 204 and 219 at
    clutter 0.2: coverage frozen at 0.030 and 0.023 from minute 5 on). Now 1 s of pushing without the
    odometry moving ends the lane like a seen obstacle: it backs off, turns away and goes round the plate."""
    world = _thin_plate_ahead()
    controller = registry.get("snake_lanes")({})
    with Simulation([world], seeds=[0], sensors=_sensor_config(controller, True), physics="hybrid") as sim:
        obs = observation(sim.observe(), sim, False)
        controller.reset(obs, Streams([(world.hash, None, 0)]))
        controller.state[:] = LANE
        controller.h0[:] = 0.0
        controller.origin[:] = obs["odometry"][:, :2]
        controller.extent[:] = [[np.nan, 10.0]]  # the wall far beyond: the plate is an obstacle on the lane
        controller.lane_u0[:] = -1.0
        reached = 0.0
        for _ in range(400):  # 12.8 s
            wheels, _ = controller.act(obs)
            obs = observation(sim.step(wheels), sim, False)
            reached = max(reached, obs["pose"][0, 0])
            if controller.state[0] == LANE:  # head-on, ps0/ps7 never see it (a real blind spot)
                assert obs["ir"][0, [0, 7]].max() < controller.params.front_threshold
    assert reached > 0.75, reached  # past the plate's end (0.6 m), along its side: pinned at 0.563 before
    assert controller.state[0] == AROUND


def test_snake_lanes_lost_follow_never_sets_the_sweep_back():
    """Going round an obstacle that gives up (20 lane widths followed) on the covered side of the lane starts
    the next lane one lane width on, not where the robot is: before, the sweep went back, met the same box and
    went round it again for the rest of the run (tuning room 200 at clutter 0.2: 0.044 after 20 min)."""
    world = World(walls=[arena_walls(1.0, 1.0)], start=(0.5, 0.5, 0.0), name="open")
    controller = registry.get("snake_lanes")({})
    width = controller.params.lane_width
    with Simulation([world], seeds=[0], sensors=_sensor_config(controller, True)) as sim:
        obs = observation(sim.observe(), sim, False)
        controller.reset(obs, Streams([(world.hash, None, 0)]))
        controller.state[:] = AROUND
        controller.h0[:] = 0.0
        controller.origin[:] = obs["odometry"][:, :2]  # the robot at v = 0, behind the lane at v = 0.3
        controller.lane_v[:] = 0.3
        controller.followed[:] = 21 * width
        controller.act(obs)
    assert controller.lane_v[0] == pytest.approx(0.3 + width)
    assert controller.d[0] == -1.0  # the next lane runs back


def _driven_to_the_next_sweep(remembered):
    """m driven (odometry) from where a sweep ends (its shift gaining no ground) to where the next sweep starts,
    with an earlier sweep's origin remembered ``remembered`` m behind the robot; the robot is in the open
    (3 m room), the sweep's boundary on its right."""
    world = World(walls=[arena_walls(3.0, 3.0)], start=(1.5, 0.3, 0.0), name="open")
    controller = registry.get("snake_lanes")({})
    with Simulation([world], seeds=[0], sensors=_sensor_config(controller, True), physics="hybrid") as sim:
        obs = observation(sim.observe(), sim, False)
        controller.reset(obs, Streams([(world.hash, None, 0)]))
        controller.state[:] = SHIFT
        controller.h0[:] = obs["odometry"][:, 2]
        controller.origin[:] = obs["odometry"][:, :2] - [1.0, 0.0]  # the lane began 1 m back
        controller.origins[:, 0] = obs["odometry"][:, :2] - [remembered, 0.0]
        controller.sweeps[:] = 1
        controller.followed[:] = 5 * controller.params.lane_width  # the shift gave up: the sweep ends
        driven, last = 0.0, obs["odometry"][0, :2].copy()
        for _ in range(2000):  # 64 s
            wheels, _ = controller.act(obs)
            if controller.sweeps[0] > 1:  # a new sweep started
                return driven
            obs = observation(sim.step(wheels), sim, False)
            driven += float(np.hypot(*(obs["odometry"][0, :2] - last)))
            last = obs["odometry"][0, :2].copy()
    raise AssertionError("no new sweep in 64 s")


def test_snake_lanes_leaves_a_spot_where_a_sweep_started():
    """A sweep that ends far from every remembered sweep origin starts the next sweep where it ends; one that
    ends near one leaves the spot on a straight run of leave_distance, then drives on to the next boundary,
    first. Before, the corner where a sweep ended decided the next sweep: in a corner pocket, or beside an
    interior wall, sweeps repeated earlier ones again and again (tuning room 308, furnished: flat at 0.16
    from minute 13 to 26, 23 sweeps in 30 min)."""
    params = registry.get("snake_lanes").Params()
    assert _driven_to_the_next_sweep(2 * params.revisit_radius) == 0.0
    assert _driven_to_the_next_sweep(0.5 * params.revisit_radius) > params.leave_distance


def test_snake_lanes_leave_runs_blind_to_the_pose_and_to_its_batch_mates(monkeypatch):
    """With a wide revisit_radius every sweep end after the first is left on a random run: the runs steer on
    odometry and IR only, and a run is the same alone and in a batch."""
    cls = registry.get("snake_lanes")
    leaves = []
    sweep_end = cls._sweep_end

    def counted(self, *args):
        leave, new_sweep, done = sweep_end(self, *args)
        leaves.append(int(leave.sum()))
        return leave, new_sweep, done

    monkeypatch.setattr(cls, "_sweep_end", counted)
    world = World(walls=[arena_walls(0.4, 0.35)], start=(0.2, 0.17, 0.5), name="small")
    eager = {"revisit_radius": 100.0}
    blind_twin("snake_lanes", world, steps=1200, params=eager)
    assert sum(leaves) >= 2, sum(leaves)  # both twins left a sweep
    leaves.clear()
    mine = Episode("snake_lanes", world, params=eager, seed=0, duration=45.0, physics="hybrid")
    mate = Episode("snake_lanes", random_world(1105, size=(2.0, 2.0), clutter=0.15), params=eager, seed=1,
                   duration=25.0, physics="hybrid")
    alone = run_episodes([mine])[0]
    together = run_episodes([mate, mine])[1]
    assert sum(leaves) >= 2, sum(leaves)  # the run left a sweep, alone and in the batch
    np.testing.assert_array_equal(alone.trajectory, together.trajectory)
    assert alone.metrics["coverage"] == together.metrics["coverage"]


def test_snake_lanes_never_starts_a_sweep_near_a_recent_sweep_origin(monkeypatch):
    """Every sweep of a run in a small room with a plate starts at least revisit_radius from the origins of the
    remembered_sweeps sweeps before it (where one would not, the spot was left first), unless max_leaves runs
    in a row came before it, and some spot was left: without the rule sweeps restarted where earlier ones had,
    the restart loop of issue 17."""
    cls = registry.get("snake_lanes")
    starts, leaves = [], []
    remember, sweep_end = cls._remember, cls._sweep_end

    def remembered(self, where, odo):
        if where[0]:
            starts.append((odo[0, :2].copy(), self.leaves[0]))
        remember(self, where, odo)

    def counted(self, *args):
        leave, new_sweep, done = sweep_end(self, *args)
        leaves.append(bool(leave[0]))
        return leave, new_sweep, done

    monkeypatch.setattr(cls, "_remember", remembered)
    monkeypatch.setattr(cls, "_sweep_end", counted)
    world = World(walls=[arena_walls(0.6, 0.5), thin_wall([(0.3, 0.2), (0.3, 0.3)])], start=(0.15, 0.25, 0.4),
                  name="small")  # sweeps of a minute or two: corners come round again
    run_episodes([Episode("snake_lanes", world, seed=0, duration=200.0, physics="hybrid")])
    params = cls.Params()
    assert len(starts) >= 3 and any(leaves), (len(starts), sum(leaves))
    for k, (start, leaves_before) in enumerate(starts):
        if leaves_before < params.max_leaves:
            for earlier, _ in starts[max(0, k - params.remembered_sweeps):k]:
                assert np.hypot(*(start - earlier)) >= params.revisit_radius


def _leave_headings(state, origin_offset, seeds=8):
    """(leave run's heading - heading from the remembered origin to the robot) (seeds,) rad, wrapped, one step
    after a spot is left: robots in a 1 m room facing the wall at x = 1 from 5 cm, one episode seed each, with a
    sweep origin remembered ``origin_offset`` (2,) m from the robot; ``state`` ALIGN: the robot has squared up to
    the wall, SHIFT: its sweep ends there (the shift gained no ground, the boundary on its right)."""
    world = World(walls=[arena_walls(1.0, 1.0)], start=(0.95, 0.5, 0.0), name="facing a wall")
    controller = registry.get("snake_lanes")({})
    with Simulation([world] * seeds, seeds=[0] * seeds, sensors=_sensor_config(controller, True)) as sim:
        obs = observation(sim.observe(), sim, False)
        controller.reset(obs, Streams([(world.hash, None, k) for k in range(seeds)]))
        odo = obs["odometry"]
        controller.state[:] = state
        controller.h0[:] = odo[:, 2] - np.pi / 2  # a shift along +h0 + pi/2: towards the wall
        controller.origin[:] = odo[:, :2] - [0.0, -1.0]
        controller.followed[:] = 5 * controller.params.lane_width  # a shift: the sweep ends
        controller.origins[:, 0] = odo[:, :2] + origin_offset
        controller.sweeps[:] = 1
        controller.act(obs)
        assert (controller.state == LEAVE).all(), controller.state
        away = np.arctan2(-origin_offset[1], -origin_offset[0])
        return wrap_angle(controller.target - away)


def test_snake_lanes_leaves_away_from_the_sweep_origin_it_is_near():
    """A spot near a remembered sweep origin is left heading away from that origin (within leave_spread / 2),
    where the boundary allows: the old sweep went from there, the ground across is likelier new. Before, the run's
    heading was uniform over the headings away from the boundary, and in the maps corridor a sweep that ended
    at the left end near the first sweep's origin was left back over the swept third (15 min: 44 %, 83 % without
    the rule); leaving away from the origin sends it down the corridor."""
    spread = registry.get("snake_lanes").Params().leave_spread
    squared = _leave_headings(ALIGN, np.array([0.0, -0.2]))  # the origin along the wall on the right
    assert np.abs(squared).max() <= 0.5 * spread + 1e-9, squared
    ended = _leave_headings(SHIFT, np.array([-0.2, 0.0]))  # the sweep ended at the wall, its origin behind
    assert np.abs(ended).max() <= 0.5 * spread + 1e-9, ended
