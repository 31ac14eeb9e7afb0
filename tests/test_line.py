"""Line followers in closed loop: laps, accuracy on the line, boxes on the line, reproducibility.

Measures, from the recorded 10 Hz trajectory (rows t, x, y, theta):

* progress: each position projected onto the closed loop
  (``path.project(Point(x, y), normalized=True)``, vectorised), unwrapped
  across the start point, in laps; positive along the path's direction,
  which is the start heading. A lap is progress >= 1.
* distance from the line: the distance of the robot's centre from the
  line's centre line, m (the line is 15 mm wide).
* while following: every sample, except on ``line_track_boxes`` those whose
  projection lies in a box's detour window: from ``DETOUR_BEFORE`` before the
  box's first point along the loop to ``DETOUR_AFTER`` after its last one.
"""

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from navbench.algorithms import registry
from navbench.episode import Episode, run_episodes
from navbench.world.scenarios import scenario

SEEDS = (0, 1)  # noise on (the Episode default): seed 0 passes the first box on the right, seed 1 on the left
SIMPLE_DURATION = 70.0  # s; a lap at 3 rad/s takes ~58 s
MODULAR_DURATION = 150.0  # s; a lap at 200 units (1.256 rad/s) takes ~131 s
BOXES_DURATION = 165.0  # s; with both detours ~145 s
DETOUR_BEFORE = 0.10  # m of loop before a box where the detour may start
DETOUR_AFTER = 0.15  # m of loop after a box by which the robot is back on the line
MAX_DETOUR_TIME = 30.0  # s inside one detour window (~15-18 s measured)


def progress(world, trajectory):
    """Unwrapped progress (T,) along the loop, laps, from the start sample."""
    path = world.lines[0].path
    s = shapely.line_locate_point(path, shapely.points(trajectory[:, 1:3]), normalized=True)
    step = (np.diff(s) + 0.5) % 1.0 - 0.5
    return np.r_[0.0, np.cumsum(step)] + s[0] % 1.0  # the start may project onto the closing end, 1.0


def line_distance(world, trajectory):
    """Distance (T,) of the robot's centre from the line's centre line, m."""
    return shapely.distance(world.lines[0].path, shapely.points(trajectory[:, 1:3]))


def detour_windows(world):
    """(start, end) arc lengths (m) of each obstacle's detour window along the loop."""
    path = world.lines[0].path
    out = []
    for ob in world.obstacles:
        s = [path.project(Point(c)) for c in ob.exterior.coords]
        out.append((min(s) - DETOUR_BEFORE, max(s) + DETOUR_AFTER))
    return out


def in_window(world, trajectory, window):
    path = world.lines[0].path
    s = shapely.line_locate_point(path, shapely.points(trajectory[:, 1:3]))
    return (s >= window[0]) & (s <= window[1])


def following(world, trajectory):
    """Mask (T,) of the samples outside every detour window."""
    mask = np.ones(len(trajectory), dtype=bool)
    for window in detour_windows(world):
        mask &= ~in_window(world, trajectory, window)
    return mask


def lap_time(world, trajectory):
    """Time of the first sample one full lap ahead of the start, s (NaN if none)."""
    prog = progress(world, trajectory)
    done = np.flatnonzero(prog - prog[0] >= 1.0)
    return trajectory[done[0], 0] if len(done) else np.nan


def winding(points, centre):
    """Winding number of the closed polygon ``points`` (N, 2) around ``centre``."""
    v = points - centre
    a = np.arctan2(v[:, 1], v[:, 0])
    turns = (np.diff(np.r_[a, a[:1]]) + np.pi) % (2 * np.pi) - np.pi
    return turns.sum() / (2 * np.pi)


def run(algorithm, world_name, duration, seeds=SEEDS, **params):
    world = scenario(world_name)
    eps = [Episode(algorithm, world, params=params, duration=duration, seed=s) for s in seeds]
    return world, run_episodes(eps)


@pytest.fixture(scope="module")
def simple_track():
    return run("line_simple", "line_track", SIMPLE_DURATION)


@pytest.fixture(scope="module")
def modular_runs():
    """line_modular on line_track and line_track_boxes, all seeds, in one batch."""
    track, boxes = scenario("line_track"), scenario("line_track_boxes")
    eps = [Episode("line_modular", track, duration=MODULAR_DURATION, seed=s) for s in SEEDS]
    eps += [Episode("line_modular", boxes, duration=BOXES_DURATION, seed=s) for s in SEEDS]
    res = run_episodes(eps)
    return (track, res[:len(SEEDS)]), (boxes, res[len(SEEDS):])


# ----------------------------------------------------------------------------- the rules, open loop


def obs_with(ground=None, ir=None):
    ground = np.atleast_2d(np.asarray(ground if ground is not None else [843.0] * 3, dtype=float))
    n = len(ground)
    ir = np.atleast_2d(np.asarray(ir if ir is not None else [67.0] * 8, dtype=float))
    return {"pose": np.zeros((n, 3)), "ground": ground, "ir": np.repeat(ir, n, axis=0) if len(ir) == 1 else ir,
            "step": 0, "dt": 0.032, "start": np.zeros((n, 3)), "goal": np.full((n, 2), np.nan)}


def test_line_simple_is_the_study_rule():
    ctl = registry.get("line_simple")({"max_speed": 2.0})
    w, b, l = 843.0, 300.0, 450.0  # white, black, a graded edge below the 500 threshold
    ground = [[w, b, w], [b, b, b], [l, w, w], [w, w, b], [w, w, w], [b, w, b], [w, 600.0, w]]
    obs = obs_with(ground)
    ctl.reset(obs, None)
    wheels, failed = ctl.act(obs)
    expected = [[2, 2], [2, 2], [1, 2], [2, 1], [-2, -2], [1, 2], [-2, -2]]
    np.testing.assert_allclose(wheels, expected)
    assert not failed.any()


def test_line_modular_lfm_and_oam_in_webots_units():
    ctl = registry.get("line_modular")()
    # No obstacle: LFM, (200 -/+ 0.4 (gs_right - gs_left)) * 0.00628, truncated to integer units.
    obs = obs_with([[543.0, 300.0, 843.0], [843.0, 300.0, 843.0], [843.9, 843.0, 700.0]])
    ctl.reset(obs, None)
    wheels, _ = ctl.act(obs)
    np.testing.assert_allclose(wheels, 0.00628 * np.array([[80, 320], [200, 200], [257, 142]]))
    # An obstacle at the front right (ps0 raw 1000 -> 700 after the offset): OAM turns left, away.
    ir = [1000.0, 400.0, 67.0, 67.0, 67.0, 67.0, 67.0, 67.0]
    obs = obs_with([[843.0, 300.0, 843.0]], ir)
    ctl.reset(obs, None)
    wheels, _ = ctl.act(obs)
    assert ctl.oam_active.all() and (ctl.oam_side == 1).all()  # RIGHT
    # DeltaS = int(0.2*0) + int(0.9*100) + int(1.2*700) = 930 -> 600; LLM inhibits OFM while on the line.
    np.testing.assert_allclose(wheels, 0.00628 * np.array([[150 - 600, 150 + 600]]))


# ----------------------------------------------------------------------------- closed loop


def test_the_lap_measure_can_fail():
    """Driving straight off the end of the straight is not a lap, nor line following."""
    world, (res,) = run("constant", "line_track", 20.0, seeds=(0,), left=3.0, right=3.0)
    assert progress(world, res.trajectory).max() < 0.5
    assert np.isnan(lap_time(world, res.trajectory))
    assert line_distance(world, res.trajectory).mean() > 0.01


def check_following(world, res, max_mean=0.01, max_any=0.02):
    tr = res.trajectory
    assert not np.isnan(lap_time(world, tr)), f"seed {res.episode.seed}: no full lap"
    mask = following(world, tr)
    assert mask.mean() > 0.5  # most of the run is line following (~70 % with the boxes)
    d = line_distance(world, tr)[mask]
    assert d.mean() < max_mean, f"seed {res.episode.seed}: mean distance {d.mean() * 1000:.1f} mm"
    assert d.max() < max_any, f"seed {res.episode.seed}: max distance {d.max() * 1000:.1f} mm"


def test_line_simple_laps_line_track(simple_track):
    world, results = simple_track
    for res in results:
        check_following(world, res)
        assert res.metrics["collisions"] == 0


def test_line_modular_laps_line_track(modular_runs):
    (world, results), _ = modular_runs
    for res in results:
        check_following(world, res, max_mean=0.002)
        assert res.metrics["collisions"] == 0


def test_line_modular_laps_line_track_boxes(modular_runs):
    _, (world, results) = modular_runs
    for res in results:
        check_following(world, res)


def test_line_modular_goes_round_each_box_and_rejoins_the_line(modular_runs):
    _, (world, results) = modular_runs
    path = world.lines[0].path
    for res in results:
        tr = res.trajectory
        prog = progress(world, tr) * path.length  # m along the loop, unwrapped
        for ob, (lo, hi) in zip(world.obstacles, detour_windows(world)):
            inside = np.flatnonzero((prog >= lo) & (prog <= hi))  # the first pass
            assert len(inside), "never reached the box"
            first = inside[: np.argmax(np.diff(np.r_[inside, inside[-1] + 2]) > 1) + 1]  # contiguous run
            assert prog[first[-1] + 1] > hi, "did not get past the box"
            assert tr[first[-1], 0] - tr[first[0], 0] < MAX_DETOUR_TIME, "stuck at the box"
            # The detour, closed back along the line, encloses the box: it went round it.
            turns = winding(tr[first, 1:3], np.array(ob.centroid.coords[0]))
            assert abs(turns) == pytest.approx(1.0, abs=1e-6)
            # Back on the line beyond it: the samples after the window are within the line.
            after = (prog > hi) & (prog < hi + 0.2)
            assert after.any() and line_distance(world, tr[after]).max() < 0.01
        assert res.metrics["collisions"] <= 2  # few contacts (0 measured)


# ----------------------------------------------------------------------------- reproducibility


SHORT = dict(algorithm="line_modular", params={}, duration=30.0, seed=3)  # reaches the first box


@pytest.fixture(scope="module")
def alone():
    return run_episodes([Episode(world=scenario("line_track_boxes"), **SHORT)])[0]


def same_result(a, b):
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    np.testing.assert_array_equal(a.contacts, b.contacts)
    keys = set(a.metrics) - {"episode_wall_s", "episode"}
    assert keys == set(b.metrics) - {"episode_wall_s", "episode"}
    for k in keys:
        x, y = a.metrics[k], b.metrics[k]
        assert x == y or (isinstance(x, float) and np.isnan(x) and np.isnan(y)), k


def test_same_seed_same_trajectory(alone):
    again = run_episodes([Episode(world=scenario("line_track_boxes"), **SHORT)])[0]
    assert len(alone.trajectory) > 250
    same_result(alone, again)


def test_result_does_not_depend_on_batch_mates(alone):
    # Batch-mates with the same sensors (so the same engine): other params (their own controller
    # group), other world, other seed, shorter duration (drops out mid-run).
    mate = Episode("line_modular", scenario("line_track"), params={"lfm_forward_speed": 300.0},
                   duration=12.0, seed=9)
    twin = Episode("line_modular", scenario("line_track_boxes"), duration=30.0, seed=4)
    res = run_episodes([mate, Episode(world=scenario("line_track_boxes"), **SHORT), twin])
    same_result(alone, res[1])
    assert not np.array_equal(res[2].trajectory, alone.trajectory)
