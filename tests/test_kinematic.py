"""The kinematic backend: agrees with pymunk away from solids, never enters one, batch-independent."""

import numpy as np
import pytest

from navbench import random_world
from navbench.episode import Episode, run_episodes
from navbench.world.epuck import BODY_RADIUS
from navbench.world.geometry import World, arena_walls, thin_wall
from navbench.world.kinematic import KinematicPhysics
from navbench.world.physics import BatchPhysics
from navbench.world.scenarios import scenario
from navbench.world.sensors import SensorConfig
from navbench.world.sim import Simulation

DT = 0.032


def _abrupt_commands(rng, steps, n, block=20):
    """Random wheel speeds, held for ``block`` steps: reversals and spins saturate the drive."""
    return np.repeat(rng.uniform(-6.28, 6.28, (steps // block + 1, n, 2)), block, axis=0)[:steps]


def _big_empty_room():
    """20 m x 20 m: a robot starting in the middle meets no wall for minutes."""
    return World(walls=[arena_walls(20.0, 20.0)], start=(10.0, 10.0, 0.3), name="big")


@pytest.mark.parametrize("dt", [DT, 0.25])
def test_contact_free_trajectories_agree_with_pymunk(dt):
    world = _big_empty_room()
    steps = int(60 / dt)
    cmds = _abrupt_commands(np.random.default_rng(4), steps, 6)
    substeps = int(np.ceil(dt / 0.004 - 1e-9))
    rigid = BatchPhysics([world] * 6, dt, substeps)
    kinematic = KinematicPhysics([world] * 6, dt, substeps)
    worst, travel = 0.0, np.zeros(6)
    for k in range(steps):
        before = kinematic.poses[:, :2].copy()
        rigid.step(cmds[k])
        kinematic.step(cmds[k])
        worst = max(worst, np.abs(rigid.poses - kinematic.poses).max())
        travel += np.hypot(*(kinematic.poses[:, :2] - before).T)
        assert not kinematic.contact.any() and not rigid.contact.any()
    assert worst < 1e-9, worst  # inertia included: the drive's force limits, as pymunk's joints apply them
    assert travel.min() > 1.0  # metres: they did drive


def test_top_speed_and_spin_rate():
    world = _big_empty_room()
    phys = KinematicPhysics([world, world], DT)
    for _ in range(60):
        phys.step(np.array([[6.28, 6.28], [-6.28, 6.28]]))
    assert phys.velocity[0, 0] ** 2 + phys.velocity[0, 1] ** 2 == pytest.approx(0.1256**2, rel=1e-9)
    assert phys.velocity[1, 2] == pytest.approx(2 * 0.02 * 6.28 / 0.052, rel=1e-9)


def _ramming(worlds, steps, dt=DT, seed=7):
    """Drive ``worlds`` mostly full ahead with random turns; yield the physics after each step."""
    phys = KinematicPhysics(worlds, dt)
    rng = np.random.default_rng(seed)
    block = max(1, int(2.0 / dt))
    for k in range(steps):
        if k % block == 0:
            cmds = np.where(rng.random((len(worlds), 1)) < 0.6, 6.28, rng.uniform(-6.28, 6.28, (len(worlds), 2)))
        phys.step(cmds)
        yield phys


def test_ramming_walls_never_enters_a_solid():
    worlds = [random_world(s, size=(2.0, 2.0), clutter=0.25) for s in range(4)]
    worlds += [scenario("dense"), scenario("circle_room"), scenario("wall_room"), scenario("u_trap")]
    worst = np.full(len(worlds), np.inf)
    contacts = np.zeros(len(worlds))
    for k, phys in enumerate(_ramming(worlds, int(180 / DT))):
        pose = phys.poses
        assert np.all(np.isfinite(pose))
        contacts += phys.contact
        if k % 3 == 0:
            for b, w in enumerate(worlds):
                xmin, ymin, xmax, ymax = w.bounds
                assert xmin < pose[b, 0] < xmax and ymin < pose[b, 1] < ymax
                worst[b] = min(worst[b], w.clearance(pose[b : b + 1, :2])[0])
    assert worst.min() >= BODY_RADIUS - 1e-9, worst - BODY_RADIUS
    assert (contacts > 100).all(), "the robots must really have been pressed against solids"


def test_one_second_steps_do_not_pass_through_a_thin_wall():
    """At dt = 1 s a step covers 12.6 cm, more than the disc's diameter: the moves are split."""
    wall = thin_wall([(1.0, 0.2), (1.0, 1.8)], width=0.001)
    world = World(walls=[arena_walls(2.0, 2.0), wall], start=(0.5, 1.0, 0.0), name="thin")
    phys = KinematicPhysics([world], 1.0)
    for _ in range(30):
        phys.step(np.array([[6.28, 6.28]]))
        assert phys.poses[0, 0] <= 1.0 - 0.0005 - BODY_RADIUS + 1e-9
    assert phys.contact[0]
    assert phys.poses[0, 0] == pytest.approx(1.0 - 0.0005 - BODY_RADIUS, abs=1e-6)


def test_an_acute_corner_holds_the_robot_outside():
    """Two thin walls meeting at 20 degrees: the robot is driven into the wedge's tip."""
    tip = np.array([1.8, 1.0])
    arms = [tip + 1.5 * np.array([-np.cos(a), np.sin(a)]) for a in (np.radians(10), np.radians(-10))]
    walls = [arena_walls(2.0, 2.0)] + [thin_wall([tuple(tip), tuple(p)], width=0.002) for p in arms]
    world = World(walls=walls, start=(0.6, 1.0, 0.0), name="wedge")
    phys = KinematicPhysics([world], DT)
    for _ in range(int(20 / DT)):
        phys.step(np.array([[6.28, 6.1]]))
        assert world.clearance(phys.poses[:, :2])[0] >= BODY_RADIUS - 1e-9
    assert phys.contact[0] and phys.poses[0, 0] > 1.0  # deep in the wedge, stopped by both arms


def test_contact_flag_when_pressed_against_a_wall():
    phys = KinematicPhysics([scenario("empty_room")], DT)
    assert not phys.contact[0]
    for _ in range(int(25 / DT)):
        phys.step(np.array([[6.28, 6.28]]))
    assert phys.contact[0]
    assert phys.poses[0, 0] == pytest.approx(5.0 - BODY_RADIUS, abs=1e-6)
    phys.step(np.array([[-6.28, -6.28]]))
    for _ in range(3):
        phys.step(np.array([[-6.28, -6.28]]))
    assert not phys.contact[0]


def test_skipping_robots_with_clearance_changes_nothing():
    """Robots far from every solid are not checked; checking every robot every step gives the same."""
    worlds = [random_world(s, size=(2.0, 2.0), clutter=0.25) for s in range(6)]
    lazy, eager = KinematicPhysics(worlds, DT), KinematicPhysics(worlds, DT)
    cmds = _abrupt_commands(np.random.default_rng(2), 1500, len(worlds), block=30)
    for k in range(1500):
        lazy.step(cmds[k])
        eager.clearance[:] = -np.inf
        eager.step(cmds[k])
        assert np.array_equal(lazy.poses, eager.poses) and np.array_equal(lazy.contact, eager.contact)


def test_a_world_moves_the_same_alone_and_in_a_batch():
    worlds = [random_world(1, clutter=0.2), scenario("dense"), random_world(2, clutter=0.1)]
    rng = np.random.default_rng(3)
    cmds = _abrupt_commands(rng, 800, 3)
    alone, batch = KinematicPhysics(worlds[1:2], DT), KinematicPhysics(worlds, DT)
    for k in range(800):
        active = rng.random(3) < 0.8
        active[1] = True
        alone.step(cmds[k, 1:2])
        batch.step(cmds[k], active)
        assert np.array_equal(alone.poses[0], batch.poses[1])


def test_episodes_on_the_kinematic_backend_match_pymunk_away_from_walls():
    """The whole loop (sensors, controllers, metrics) on both backends, in the open."""
    world = _big_empty_room()
    eps = [Episode(name, world, seed=1, duration=60.0, task="coverage") for name in ("random", "spiral", "snake")]
    rigid = run_episodes(eps)
    kinematic = run_episodes([Episode(**{**ep.__dict__, "physics": "kinematic"}) for ep in eps])
    for a, b in zip(rigid, kinematic):
        assert np.abs(a.trajectory - b.trajectory).max() < 1e-9
        assert a.metrics["coverage"] == pytest.approx(b.metrics["coverage"], abs=1e-3)


def test_simulation_selects_the_backend_and_refuses_unknown_ones():
    sim = Simulation([scenario("empty_room")], sensors=SensorConfig(ir=True), physics="kinematic")
    assert isinstance(sim.physics, KinematicPhysics)
    assert sim.step(np.array([[6.28, 6.28]]))["ir"].shape == (1, 8)
    with pytest.raises(ValueError, match="unknown physics"):
        Simulation([scenario("empty_room")], physics="bullet")


def test_the_default_sub_step_stays_4_ms_whatever_the_control_step():
    assert Simulation([scenario("empty_room")]).physics.substeps == 8
    assert Simulation([scenario("empty_room")], dt=0.25).physics.substeps == 63
    assert Simulation([scenario("empty_room")], dt=0.25, physics="kinematic").physics.substeps == 63


def test_sub_steps_too_long_to_stop_at_a_thin_wall_are_refused():
    with pytest.raises(ValueError, match="sub-steps must be at most"):
        KinematicPhysics([scenario("empty_room")], 1.0, substeps=2)
    with pytest.raises(ValueError, match="sub-steps must be at most"):
        Simulation([scenario("empty_room")], dt=1.0, substeps=1, physics="kinematic")


def test_a_start_inside_a_solid_is_refused():
    from shapely.geometry import box

    world = World(walls=[arena_walls(2.0, 2.0)], obstacles=[box(0.5, 0.5, 1.5, 1.5)], start=(1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="starts inside a solid"):
        KinematicPhysics([world], DT)


@pytest.mark.parametrize("start", [(1.62, 1.0, 0.0), (0.5, 0.02, 0.0)])
def test_a_start_overlapping_a_solid_is_pushed_out(start):
    """The disc overlaps the wedge's arms, or the wall of the room (its centre just inside)."""
    tip = np.array([1.8, 1.0])
    arms = [tip + 1.5 * np.array([-np.cos(a), np.sin(a)]) for a in (np.radians(10), np.radians(-10))]
    walls = [arena_walls(2.0, 2.0)] + [thin_wall([tuple(tip), tuple(p)], width=0.002) for p in arms]
    world = World(walls=walls, start=start, name="wedge")
    phys = KinematicPhysics([world], DT)
    for _ in range(int(10 / DT)):
        phys.step(np.array([[-6.28, -6.28]]) if start[0] > 1.0 else np.array([[6.28, 6.28]]))
    assert world.clearance(phys.poses[:, :2])[0] >= BODY_RADIUS - 1e-9
    assert phys.clear[0]


def test_a_centre_exactly_on_a_wall_is_pushed_back_to_the_side_it_came_from():
    phys = KinematicPhysics([scenario("empty_room")], DT)
    phys.poses[0, :2] = (0.5, 0.0)  # on the inner face of the bottom wall, coming from y = 0.04
    phys.clearance[0] = -1.0
    phys._resolve(np.array([0]), np.array([[0.5, 0.04]]))
    assert phys.poses[0, :2] == pytest.approx((0.5, BODY_RADIUS), abs=1e-8)
    assert phys.contact[0] and phys.clear[0]


def _free_drive_twin(pose, vel, target, n, dt_sub, max_dv, max_dw):
    """The free drive one sub-step at a time, every clamp applied every sub-step (free_drive's twin)."""
    max_dv2 = max_dv * max_dv
    for _ in range(n):
        dv = target - vel
        norm2 = dv[:, 0] * dv[:, 0] + dv[:, 1] * dv[:, 1]
        over = norm2 > max_dv2
        dv[over, :2] *= (max_dv / np.sqrt(norm2[over]))[:, None]
        np.clip(dv[:, 2], -max_dw, max_dw, out=dv[:, 2])
        pose = pose + vel * dt_sub
        vel = vel + dv
    return pose, vel


@pytest.mark.parametrize("n", [1, 3, 8])
def test_free_drive_is_its_sub_step_by_sub_step_twin_bit_for_bit(n):
    from navbench.world.kinematic import free_drive

    rng = np.random.default_rng(n)
    for scale in (1e-3, 0.02, 0.2, 3.0):  # from no clamp at all to clamps in every sub-step
        pose, vel = rng.normal(size=(40, 3)), rng.normal(scale=scale, size=(40, 3))
        target = vel + rng.normal(scale=scale, size=(40, 3)) * (rng.random((40, 1)) < 0.5)
        fast = free_drive(pose, vel.copy(), target, n, 0.004, 0.025, 0.3)
        slow = _free_drive_twin(pose, vel.copy(), target, n, 0.004, 0.025, 0.3)
        assert all(np.array_equal(a, b) for a, b in zip(fast, slow))
