"""roomba: iRobot's multi-mode behaviour set on IR and odometry only."""

import numpy as np
from shapely.geometry import box

from navbench.algorithms import registry
from navbench.algorithms.roomba import BOUNCE, FOLLOW, SPOT, TURN
from navbench.episode import _sensor_config
from navbench.world.generate import random_world
from navbench.world.geometry import World, arena_walls
from navbench.world.noise import Streams
from navbench.world.sim import Simulation
from tests.twins import observation


def test_roomba_switches_modes_on_ir_and_odometry_alone():
    """The same wheel speeds step by step with obs["pose"] NaN, and within 90 s in a small cluttered room
    it passes through every behaviour: spot spiral, obstacle following, random-angle turns, bounce runs;
    its bounce turns are drawn across the configured range (not one fixed angle), short of a half turn."""
    world = random_world(1300, size=(2.0, 2.0), clutter=0.1)
    cls = registry.get("roomba")
    params = {"follow_min_s": 2.0, "follow_max_s": 6.0, "follow_after_bumps": 2}
    seen, blind = cls(params), cls(params)
    states, turns = set(), []
    with Simulation([world], seeds=[0], sensors=_sensor_config(seen, True)) as sim:
        obs = sim.observe()
        for c in (seen, blind):
            c.reset(observation(obs, sim, False), Streams([(world.hash, None, 0)]))
        for _ in range(int(90 / sim.dt)):
            before = seen.state[0]
            wheels, _ = seen.act(observation(obs, sim, False))
            other, _ = blind.act(observation(obs, sim, True))
            np.testing.assert_array_equal(wheels, other)
            if seen.state[0] == TURN and before != TURN:
                turns.append(abs(float(np.angle(np.exp(1j * (seen.target[0] - obs["odometry"][0, 2]))))))
            states.add(int(seen.state[0]))
            obs = sim.step(wheels)
    assert states == {SPOT, BOUNCE, TURN, FOLLOW}
    p = seen.params
    assert len(turns) >= 3 and all(p.turn_min - 0.01 <= t <= p.turn_max + 0.01 for t in turns), turns
    assert np.ptp(turns) > 0.3, turns  # random angles, not one
    assert max(turns) < np.pi - 0.5, turns  # never a half turn back along the track just driven


def _seconds_to_leave_corridor(params, limit_s=60.0):
    """s until roomba, started in a 10 cm wide corridor between two boxes (every heading shows it an
    obstacle on the front IR), is out of it; inf if not within ``limit_s``."""
    world = World(walls=[arena_walls(1.5, 1.0), box(0.45, 0.55, 1.05, 0.9), box(0.45, 0.1, 1.05, 0.45)],
                  start=(0.75, 0.5, 0.0), name="corridor")
    controller = registry.get("roomba")(params)
    with Simulation([world], seeds=[0], sensors=_sensor_config(controller, True), physics="hybrid") as sim:
        obs = sim.observe()
        controller.reset(observation(obs, sim, False), Streams([(world.hash, None, 0)]))
        for k in range(int(limit_s / sim.dt)):
            wheels, _ = controller.act(observation(obs, sim, False))
            obs = sim.step(wheels)
            if not 0.45 < obs["pose"][0, 0] < 1.05:
                return (k + 1) * sim.dt
    return np.inf


def test_roomba_escapes_a_gap_where_every_heading_is_blocked():
    """Wedged in a gap, a turn that never sees a clear front ends after escape_after once straight ahead
    (ps0, ps7) is clear, and the robot drives out; without it (escape_after an hour) it spins in place."""
    assert _seconds_to_leave_corridor({}) < 40.0
    assert _seconds_to_leave_corridor({"escape_after": 3600.0}) == np.inf
