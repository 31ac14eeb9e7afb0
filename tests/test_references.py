"""The committed references meet the thresholds their issues name (issues 16 and 17: "checked on the
committed reference by a test"). The references are full-size sweeps (results/reference/<config>/, world
seeds >= 2,000); these tests read their tables, and test_sweep's replay test reproduces their rows.

A threshold the current reference misses is a strict xfail naming the measured figure: it fails as soon
as a regenerated reference meets it, so the mark comes off then.
"""

from pathlib import Path

import pandas as pd
import pytest

REFERENCE = Path(__file__).resolve().parents[1] / "results" / "reference"


def runs(name):
    return pd.read_parquet(REFERENCE / name / "runs.parquet")


def summary(name):
    return pd.read_csv(REFERENCE / name / "summary.csv")


def median(table, condition, algorithm, metric="coverage"):
    row = table[(table.condition == condition) & (table.algorithm == algorithm) & (table.metric == metric)
                & (table.statistic == "median")]
    assert len(row) == 1, (condition, algorithm, metric)
    return float(row["median"].iloc[0])


# -- vacuum (issue 17): 60 simulated minutes ------------------------------------------------------------

EMPTY_ROOM_EVERY_SEED = {"bcd": 0.98, "boustrophedon_online": 0.95, "snake_lanes": 0.90, "spiral_rect": 0.95}


@pytest.mark.parametrize("algorithm", EMPTY_ROOM_EVERY_SEED)
def test_vacuum_empty_room_every_seed(algorithm):
    table = runs("vacuum")
    cov = table[(table.condition == "empty_room") & (table.algorithm == algorithm)].coverage
    assert len(cov) >= 5 and cov.min() >= EMPTY_ROOM_EVERY_SEED[algorithm], cov.tolist()


@pytest.mark.parametrize("condition, algorithm, floor", [
    ("clutter 0.10", "bcd", 0.95),
    ("clutter 0.10", "boustrophedon_online", 0.85),
    ("clutter 0.10", "spiral_stc", 0.75),
    ("clutter 0.20", "bcd", 0.90),
    ("clutter 0.20", "boustrophedon_online", 0.75),
])
def test_vacuum_clutter_medians(condition, algorithm, floor):
    assert median(summary("vacuum"), condition, algorithm) >= floor


def test_vacuum_roomba_beats_random_on_the_same_worlds():
    paired = pd.read_csv(REFERENCE / "vacuum" / "paired.csv")
    row = paired[(paired.condition == "clutter 0.10") & (paired.metric == "coverage")
                 & (((paired.a == "roomba") & (paired.b == "random")) | ((paired.a == "random") & (paired.b == "roomba")))]
    assert len(row) == 1
    low, high = float(row.ci_low.iloc[0]), float(row.ci_high.iloc[0])
    assert (low > 0) if row.a.iloc[0] == "roomba" else (high < 0)


def test_vacuum_no_competent_method_below_30_percent_in_clutter():
    table = summary("vacuum")
    methods = set(table.algorithm)
    literal = {"snake", "zigzag", "spiral"}  # the study's own patterns may be poor
    for algorithm in sorted(methods - literal):
        assert median(table, "clutter 0.10", algorithm) >= 0.30, algorithm


# -- goal (issue 16): 900 s, perfect localisation ---------------------------------------------------------

ROOMS = ("clutter 0.10", "clutter 0.20")  # the 50 random 5 m rooms at clutter 0.1-0.2 (25 each, 2 seeds)
COMPLETE_BUGS = ("bug1", "alg1", "alg2", "dist_bug", "tangent_bug")


def goal_runs(algorithm, conditions):
    table = runs("goal")
    picked = table[(table.algorithm == algorithm) & table.condition.isin(conditions)]
    assert len(picked) >= 2 * len(conditions), (algorithm, conditions)
    return picked


@pytest.mark.parametrize("algorithm", COMPLETE_BUGS)
def test_goal_complete_bugs_reach_95_percent_of_the_rooms(algorithm):
    success = goal_runs(algorithm, ROOMS).success
    assert len(success) == 100 and success.mean() >= 0.95, success.mean()


@pytest.mark.parametrize("algorithm", COMPLETE_BUGS)
def test_goal_complete_bugs_reach_the_u_trap_and_flag_the_enclosed_goal(algorithm):
    assert goal_runs(algorithm, ["u_trap"]).success.all()
    enclosed = goal_runs(algorithm, ["enclosed_goal"])
    assert enclosed.failed_flag.all() and not enclosed.success.any()


@pytest.mark.parametrize("algorithm", ["dwa", "vfh"])
def test_goal_reactive_planners_reach_85_percent_mostly_clean(algorithm):
    picked = goal_runs(algorithm, ["clutter 0.10"])
    reached = picked[picked.success.astype(bool)]
    assert picked.success.mean() >= 0.85, picked.success.mean()
    assert reached.success_clean.mean() >= 0.90, reached.success_clean.mean()


def test_goal_planner_reaches_every_room_near_the_shortest_path_and_forests_cleanly():
    rooms = goal_runs("planner", ROOMS)
    assert rooms.success.all() and rooms.spl.mean() >= 0.9, rooms.spl.mean()
    for forest in ("forest 0.10", "forest 0.15"):
        assert goal_runs("planner", [forest]).success_clean.mean() >= 0.95, forest


def test_goal_no_reached_run_is_shorter_than_the_shortest_path():
    table = runs("goal")
    reached = table[table.success.astype(bool)]
    assert len(reached) > 1000 and (reached.path_ratio >= 0.999).all(), reached.path_ratio.min()


# -- odometry (issue 16): the Bug family steering on dead reckoning under wheel slip -------------------

SLIP_LEVELS = ("0", "0.005", "0.01", "0.02", "0.05")  # odometry_noise, relative per-step wheel slip


def odometry_success():
    """(method, level) -> success rate over the 40 runs (20 rooms at clutter 0.1, 2 seeds); level is
    "perfect" (true pose) or an odometry_noise of dead reckoning."""
    table = runs("odometry")
    method = table.algorithm.str.split("-").str[0]
    level = table.algorithm.str.split("-").str[-1]
    rates = table.success.astype(float).groupby([method, level]).agg(["mean", "size"])
    assert (rates["size"] == 40).all(), rates
    return rates["mean"]


def test_odometry_without_slip_reaches_the_goals_perfect_localisation_reaches():
    rates = odometry_success()
    for method in rates.index.levels[0]:
        assert abs(rates[method, "0"] - rates[method, "perfect"]) <= 1 / 40, method


def test_odometry_every_bug_falls_sharply_and_steadily_with_wheel_slip():
    """McGuire et al. 2019's finding: success with dead reckoning falls sharply as odometry noise grows."""
    rates = odometry_success()
    for method in rates.index.levels[0]:
        by_level = [rates[method, level] for level in SLIP_LEVELS]
        assert all(b <= a + 1 / 40 for a, b in zip(by_level, by_level[1:])), (method, by_level)
        assert by_level[3] <= 0.5 * rates[method, "perfect"] and by_level[4] <= 0.3, (method, by_level)
