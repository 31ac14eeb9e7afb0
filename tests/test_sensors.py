"""Sensor models in the batch engine: IR, ground, lidar, odometry, noise streams."""

import numpy as np
import pytest

from navbench import World, random_world
from navbench.world import noise, sensors
from navbench.world.epuck import BODY_RADIUS, IR_MAX_RANGE, IR_POSES
from navbench.world.geometry import arena_walls
from navbench.world.scenarios import scenario
from navbench.world.sensors import SensorConfig
from navbench.world.sim import Simulation

QUIET = SensorConfig(noise=False, lidar=True)


def room(start, size=(1.0, 1.0), **kw):
    return World(walls=[arena_walls(*size)], start=start, **kw)


def test_ir_reads_the_webots_table_facing_a_wall():
    # ps0/ps7 sit 3.0 cm ahead of the centre; with the wall 1 cm ahead of ps7's
    # origin along its ray the reading is the table value at 0.01 m (1465.73).
    heading = IR_POSES[7, 2]
    x_sensor = 0.030 * np.cos(0.0) - 0.010 * np.sin(0.0)
    d = 0.01
    x = 1.0 - x_sensor - d * np.cos(heading)
    sim = Simulation([room((x, 0.5, 0.0))], sensors=QUIET)
    ir = sim.observe()["ir"][0]
    assert ir[7] == pytest.approx(1465.73, rel=1e-9)
    assert ir[3] == pytest.approx(67.19) and ir[4] == pytest.approx(67.19)


def test_ir_touching_a_wall_never_reads_4095():
    # The origins sit inside the body: touching head-on, ps0/ps7 see the wall
    # 7 mm / cos(17.2 deg) = 7.3 mm away (raw ~1820); ps1/ps6 15 mm / cos(45.9 deg) = 21.6 mm.
    sim = Simulation([room((1.0 - BODY_RADIUS, 0.5, 0.0))], sensors=QUIET)
    ir = sim.observe()["ir"][0]
    assert 1700 < ir[0] < 2000 and 1700 < ir[7] < 2000
    assert 234.93 < ir[1] < 383.84 and 234.93 < ir[6] < 383.84


def test_ir_noise_is_relative_and_seeded():
    world = room((0.95, 0.5, 0.0))
    a = Simulation([world], seeds=[1]).observe()["ir"][0]
    b = Simulation([world], seeds=[1]).observe()["ir"][0]
    c = Simulation([world], seeds=[2]).observe()["ir"][0]
    clean = Simulation([world], sensors=SensorConfig(noise=False)).observe()["ir"][0]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(np.abs(a - clean) < 0.3 * clean)


def test_ground_sensors_straddle_the_black_line():
    world = scenario("line_track")  # the start is on the line, heading along it
    gs = Simulation([world], sensors=QUIET).observe()["ground"][0]
    assert gs[1] == pytest.approx(300.0)
    white = 1000 - 700 * (0.0033 / 0.92) / 0.016
    assert gs[0] == pytest.approx(white) and gs[2] == pytest.approx(white)
    assert 840 < white < 846


def test_ground_reading_blends_across_a_line_edge():
    from shapely.geometry import LineString

    from navbench.world.geometry import FloorLine

    values = []
    for offset in np.linspace(-0.02, 0.02, 41):
        world = room((0.5, 0.5, 0.0), lines=[FloorLine(LineString([(0.2, 0.5 + offset), (0.9, 0.5 + offset)]))])
        values.append(Simulation([world], sensors=QUIET).observe()["ground"][0, 1])
    values = np.array(values)
    assert values.min() == pytest.approx(300.0) and values.max() > 840
    centre = np.argmin(values)
    assert np.all(np.diff(values[: centre + 1]) <= 1e-9) and np.all(np.diff(values[centre:]) >= -1e-9)
    assert ((values > 301) & (values < 840)).sum() >= 4  # a graded edge, not a step


def test_lidar_beam_order_and_ranges():
    n = 8
    sim = Simulation([room((0.3, 0.6, 0.0))], sensors=SensorConfig(noise=False, lidar=True, lidar_beams=n))
    ranges = sim.observe()["lidar"][0]
    half = np.pi / n  # beams sit half a beam off the axes
    assert ranges[n // 2] == pytest.approx(min(0.7 / np.cos(half), 0.4 / np.sin(half)))  # ahead (+x)
    assert ranges[n // 4] == pytest.approx(min(0.4 / np.cos(half), 0.3 / np.sin(half)))  # left (+y)
    assert ranges[0] == pytest.approx(min(0.3 / np.cos(half), 0.6 / np.sin(half)))  # behind


def test_lidar_out_of_range_returns_max_range_and_noise_stays_in_range():
    sim = Simulation([scenario("empty_room")], sensors=SensorConfig(lidar=True, lidar_range=1.5))
    for _ in range(3):
        ranges = sim.step(np.zeros((1, 2)))["lidar"][0]
        np.testing.assert_array_equal(ranges, 1.5)
    sim = Simulation([room((0.5, 0.5, 0.0))], sensors=SensorConfig(lidar=True))
    ranges = sim.observe()["lidar"][0]
    assert np.all((ranges >= 0) & (ranges <= 1.5)) and np.all(ranges < 1.0)


def test_odometry_tracks_the_true_pose_and_drifts_with_slip():
    world = scenario("empty_room")
    exact = Simulation([world], sensors=SensorConfig(noise=False, ir=False, ground=False))
    webots = Simulation([world], sensors=SensorConfig(ir=False, ground=False))
    slippy = Simulation([world], sensors=SensorConfig(ir=False, ground=False, odometry_noise=0.1))
    cmd = np.array([[6.28, 4.0]])
    for _ in range(300):
        obs_e, obs_w, obs_s = exact.step(cmd), webots.step(cmd), slippy.step(cmd)
    err = lambda o: np.hypot(*(o["odometry"][0, :2] - o["pose"][0, :2]))
    assert err(obs_e) < 2e-3  # 1.1 m of arc: dead reckoning within 0.2 %
    assert err(obs_w) < 5e-3
    assert err(obs_s) > 5 * err(obs_w)
    assert np.all(np.abs(obs_w["encoders"] / (2 * np.pi / 1000) - np.round(obs_w["encoders"] / (2 * np.pi / 1000))) < 1e-6)


def test_a_world_senses_the_same_alone_and_in_a_batch():
    a = random_world(4, clutter=0.2)
    mates = [scenario("dense"), a, random_world(5, clutter=0.1), scenario("line_track")]
    cfg = SensorConfig(lidar=True, odometry_noise=0.02)
    alone = Simulation([a], seeds=[9], sensors=cfg)
    batch = Simulation(mates, seeds=[1, 9, 2, 3], sensors=cfg)
    rng = np.random.default_rng(0)
    for _ in range(150):
        cmd = rng.uniform(-6.28, 6.28, (4, 2))
        oa, ob = alone.step(cmd[1:2]), batch.step(cmd)
        for key in ("pose", "odometry", "encoders", "ir", "ground", "lidar", "contact"):
            np.testing.assert_array_equal(oa[key][0], ob[key][1], err_msg=key)


def test_noise_streams_are_pure_functions_of_key_step_and_index():
    keys = np.array([noise.stream_key("w", 1, 2, "ir"), noise.stream_key("w", 1, 3, "ir")])
    np.testing.assert_array_equal(noise.normal(keys, 7, 8), noise.normal(keys, 7, 8))
    np.testing.assert_array_equal(noise.normal(keys[1:], 7, 8)[0], noise.normal(keys, 7, 8)[1])
    assert not np.array_equal(noise.normal(keys, 7, 8)[0], noise.normal(keys, 8, 8)[0])
    assert noise.stream_key("w", 1, 2, "ir") != noise.stream_key("w", 1, 2, "lidar")


def test_noise_statistics():
    keys = np.array([noise.stream_key("stats", i) for i in range(50)])
    u = np.concatenate([noise.uniform(keys, s, 200).ravel() for s in range(20)])
    z = np.concatenate([noise.normal(keys, s, 200).ravel() for s in range(20)])
    assert u.min() > 0 and u.max() < 1
    assert abs(u.mean() - 0.5) < 0.005 and abs(u.var() - 1 / 12) < 0.002
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01
    assert abs(np.mean(z**4) - 3) < 0.1
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.01


def test_bad_sensor_settings_are_refused():
    with pytest.raises(ValueError, match="lidar_beams"):
        SensorConfig(lidar_beams=0)
    with pytest.raises(ValueError, match="ir_noise"):
        SensorConfig(ir_noise=float("nan"))
    with pytest.raises(ValueError, match="lidar_fov"):
        SensorConfig(lidar_fov=7.0)


def test_finished_worlds_keep_their_readings_and_others_are_unaffected():
    worlds = [scenario("dense"), random_world(6, clutter=0.2), scenario("line_track")]
    cfg = SensorConfig(lidar=True)
    full = Simulation(worlds, seeds=[1, 2, 3], sensors=cfg)
    part = Simulation(worlds, seeds=[1, 2, 3], sensors=cfg)
    cmd = np.tile([4.0, 5.0], (3, 1))
    active = np.array([True, False, True])
    for _ in range(30):
        a = full.step(cmd)
        b = part.step(cmd, active=active)
    for key in ("ir", "ground", "lidar", "pose"):
        np.testing.assert_array_equal(a[key][active], b[key][active])
    frozen = Simulation(worlds, seeds=[1, 2, 3], sensors=cfg).observe()
    np.testing.assert_array_equal(b["pose"][1], frozen["pose"][1])
    assert "lidar" not in Simulation(worlds, sensors=SensorConfig()).observe()


def test_one_noise_pass_gives_each_streams_own_numbers():
    """NormalBlock draws exactly what normal(keys, step, n) gives per stream (its simple twin)."""
    keys = {name: np.array([noise.stream_key("w", s, 0, name) for s in range(5)])
            for name in ("ir", "ground", "lidar")}
    sizes = {"ir": 8, "ground": 3, "lidar": 36}
    block = noise.NormalBlock(keys, sizes)
    idx = np.array([0, 2, 3])
    for step in (0, 1, 17, 2**40):
        got = block.draw(step, idx)
        for name, n in sizes.items():
            assert np.array_equal(got[name], noise.normal(keys[name][idx], step, n))


def test_noise_of_some_entries_is_their_share_of_the_whole_block():
    """normal_at draws only the entries asked for (the lidar beams that hit), the same to the bit."""
    keys = np.array([noise.stream_key("w", s, 0, "lidar") for s in range(6)])
    rng = np.random.default_rng(2)
    for step in (0, 5, 2**40):
        flat = np.flatnonzero(rng.random(6 * 180) < 0.4)
        assert np.array_equal(noise.normal_at(keys, step, 180, flat), noise.normal(keys, step, 180).ravel()[flat])


def test_lidar_noise_touches_only_beams_that_hit():
    ranges = np.array([[0.3, 1.5, 1.2, 1.5, np.nan], [1.5, 0.0, 1.49, 1.5, np.nextafter(1.5, 0.0)]])
    z = np.random.default_rng(0).normal(size=ranges.shape)
    got = sensors.lidar_ranges(ranges, 1.5, z, 0.01)
    hit = ranges < 1.5
    assert np.all(got[~hit] == 1.5)
    whole_block = np.where(hit, np.minimum(np.maximum(ranges + z * (0.01 * 1.5), 0.0), 1.5), 1.5)
    assert np.array_equal(got, whole_block)  # what noise on every beam gave, to the bit
    assert np.array_equal(sensors.lidar_ranges(ranges, 1.5, lambda flat: z.ravel()[flat], 0.01), got)


def test_an_observation_handed_out_never_changes_afterwards():
    """The engine never writes into an observation it has handed out (full steps, partial
    steps with finished worlds, both), and what a caller does to one never reaches the engine."""
    worlds = [random_world(s, size=(2.0, 2.0), clutter=0.2) for s in range(3)]
    sim = Simulation(worlds, seeds=[1, 2, 3], sensors=SensorConfig(ir=True, ground=True, lidar=True))
    wheels = np.array([[3.0, 6.0], [6.0, 3.0], [5.0, 5.0]])
    kept = []
    for k in range(12):
        active = None if k < 4 else np.array([True, k % 2 == 0, k < 8])
        obs = sim.step(wheels, active)
        kept.append((obs, {key: np.copy(v) for key, v in obs.items()}))
    for obs, snapshot in kept:
        for key, value in snapshot.items():
            np.testing.assert_array_equal(obs[key], value, err_msg=key)
    twin = Simulation(worlds, seeds=[1, 2, 3], sensors=SensorConfig(ir=True, ground=True, lidar=True))
    for k in range(12):
        active = None if k < 4 else np.array([True, k % 2 == 0, k < 8])
        obs = twin.step(wheels, active)
        for key, value in obs.items():
            if isinstance(value, np.ndarray):
                value[...] = 0  # a careless controller
        np.testing.assert_array_equal(twin.physics.poses, kept[k][0]["pose"])
    np.testing.assert_array_equal(twin.observe()["lidar"], sim.observe()["lidar"])
    for key in ("encoders", "odometry", "ir", "ground"):
        np.testing.assert_array_equal(twin.observe()[key], sim.observe()[key], err_msg=key)


@pytest.mark.parametrize("batch", [1, 3, 64])
def test_noise_drawn_ahead_is_the_noise_of_each_step(batch, monkeypatch):
    """Small batches draw several steps' noise in one pass: the same numbers as one step at a time,
    in any order of steps and for any subset of robots."""
    names = ("ir", "ground")
    keys = {name: np.array([noise.stream_key("w", s, 0, name) for s in range(batch)]) for name in names + ("lidar",)}
    sizes = {"ir": 8, "ground": 3}
    block, beams = noise.NormalBlock(keys, sizes), noise.BeamNormals(keys["lidar"], 180)
    assert (block.ahead > 1 and beams.ahead > 1) if batch == 1 else beams.ahead == 1 or batch == 3
    rng = np.random.default_rng(batch)
    for step in [0, 1, 2, 63, 64, 65, 3, 200, 2**40, 2**40 + 1]:
        idx = np.sort(rng.choice(batch, size=rng.integers(1, batch + 1), replace=False))
        got = block.draw(step, idx)
        for name, n in sizes.items():
            assert np.array_equal(got[name], noise.normal(keys[name][idx], step, n))
        flat = np.flatnonzero(rng.random(len(idx) * 180) < 0.5)
        whole = noise.normal(keys["lidar"][idx], step, 180)
        assert np.array_equal(beams.at(step, idx, flat), whole.ravel()[flat])
        z = beams.for_step(step, idx)  # what the lidar model gets: every beam's, or the hits' on demand
        assert np.array_equal(z(flat), whole.ravel()[flat]) if callable(z) else np.array_equal(z, whole)

@pytest.mark.parametrize("batch", [1, 11, 64, 3000])
def test_named_streams_drawn_ahead_are_the_numbers_of_each_step(batch):
    """Streams.normal / uniform (controllers' randomness, odometry slip) draw small batches' numbers
    several steps ahead: the same numbers as normal(keys, step, n) / uniform(keys, step, n) at each
    step, across block boundaries and jumps, and each call a new array a controller may change."""
    streams = noise.Streams(("w", s, 3 * s) for s in range(batch))
    for step in [0, 1, 2, 63, 64, 65, 3, 200, 2**40, 2**40 + 1, 1]:
        for n in (1, 3):
            for name, twin in (("normal", noise.normal), ("uniform", noise.uniform)):
                got = getattr(streams, name)("s", step, n)
                assert np.array_equal(got, twin(streams.keys("s"), step, n)), (name, step, n)
                got[...] = -1.0  # a careless caller changes nothing the next call returns
    assert np.array_equal(streams.uniform("s", 64, 3), noise.uniform(streams.keys("s"), 64, 3))
    assert (streams._ahead[(noise.uniform, "s", 3)] is None) == (batch == 3000)  # big batches draw step by step



@pytest.mark.parametrize("resolution", [0.0, 2 * np.pi / 1000])
def test_odometry_of_one_robot_is_its_row_of_a_batch(resolution):
    """A lone robot's odometry runs on Python numbers: encoders and pose equal its row of a batch
    to the bit (signed zeros included), through tiny backward moves, small steps, spins past pi
    (wrapped) and quantisation ties."""
    rng = np.random.default_rng(5)
    start = np.array([[0.3, -0.2, 3.0], [1.0, 1.0, -1.0]])
    alone, batch = sensors.Odometry(start[:1], resolution), sensors.Odometry(start, resolution)
    pose = start.copy()
    for step in range(500):
        move = rng.normal(scale=[0.004, 0.004, 0.2], size=(2, 3)) * (10.0 if step % 50 == 0 else 1.0)
        if step < 3:  # a first move slightly backwards: encoders round to -0.0
            move = np.array([[-1e-5 * np.cos(start[0, 2]), -1e-5 * np.sin(start[0, 2]), 0.0]] * 2)
        new = pose + move
        alone.update(pose[:1], new[:1])
        batch.update(pose, new)
        pose = new
        assert alone.readings[0].tobytes() == batch.readings[0].tobytes()
        assert alone.pose[0].tobytes() == batch.pose[0].tobytes()


@pytest.mark.parametrize("noisy", [True, False])
def test_readings_from_fixed_levels_are_those_of_the_sensor_models(noisy):
    """Bare floors and a lone robot's empty IR cell reuse levels computed once: the same readings
    as ground_values / ir_values computed afresh (their simple twins), and the cache stays intact."""
    worlds = [random_world(s, size=(2.0, 2.0), clutter=0.0) for s in range(3)]
    worlds[1] = World(walls=worlds[1].walls, start=worlds[1].start, floor_reflectance=0.4)
    sim = Simulation(worlds, sensors=SensorConfig(noise=noisy))
    rng = np.random.default_rng(3)
    floor = np.repeat(sim.floor[:, None], 3, axis=1)
    for _ in range(3):
        z = rng.normal(size=(3, 3)) if noisy else None
        got = sim._ground(sim.physics.poses, sim.lines, sim.line_world, sim.floor, z)
        assert got.tobytes() == sensors.ground_values(floor, z).tobytes()
        got[...] = -1.0  # a caller writing into its readings
    lone = Simulation(worlds[:1], sensors=SensorConfig(noise=noisy))
    segs, circs = lone.geometry.grid.cell_items(0, *lone.physics.poses[0, :2].tolist())
    assert len(segs) == 0 and len(circs) == 0  # the start's cell is empty: the levels path
    for _ in range(3):
        z = rng.normal(size=(1, 8)) if noisy else None
        got = lone._ir(np.array([0]), lone.physics.poses, z)
        assert got.tobytes() == sensors.ir_values(np.full((1, 8), IR_MAX_RANGE), z).tobytes()
        got[...] = -1.0


def test_one_robots_ir_is_its_row_of_a_batch_near_walls_and_obstacles():
    """A lone robot's IR runs on Python numbers (ir_rays_one, raycast.cast_lone): readings and ray
    origins equal its row of a batch to the bit, at poses 0-8 cm from walls and obstacles."""
    worlds = [scenario("dense"), random_world(3, clutter=0.3), scenario("wall_room")]
    batch = Simulation(worlds)
    alone = [Simulation([w]) for w in worlds]
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(150):
        poses = []
        for w in worlds:
            a, b = np.split(w.segments[rng.integers(len(w.segments))], 2)
            poses.append([*(a + rng.random() * (b - a) + rng.uniform(-0.08, 0.08, 2)), rng.uniform(-4, 4)])
        poses = np.array(poses)
        z = rng.normal(size=(3, 8))
        rows = batch._ir(np.arange(3), poses, z)
        for k, sim in enumerate(alone):
            assert sim._ir(np.array([0]), poses[k:k + 1], z[k:k + 1]).tobytes() == rows[k:k + 1].tobytes()
            origins, angles = sensors.ir_rays_one(poses[k:k + 1])
            o, a = sensors.ir_rays(poses[k:k + 1])
            assert np.array(origins).tobytes() == o[0].tobytes() and np.array(angles).tobytes() == a[0].tobytes()
        hits += int((rows > 100).sum())
    assert hits > 100  # many rays see something
