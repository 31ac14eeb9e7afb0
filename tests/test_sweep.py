"""Sweeps end to end: outputs and schema, run identity, determinism across workers, resume, bad input."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from navbench.cli import main
from navbench.sweep import run_sweep
from navbench.sweep.config import expand, load_config
from navbench.sweep.storage import RUNS_SCHEMA

SMALL = """
name: small
algorithms:
  - random
  - {name: zigzag, params: {speed: 4.0}}
worlds:
  - scenario: empty_room
  - random: {size: [2.0, 2.0], clutter: 0.1}
    world_seeds: 2
    label: tiny
seeds: 2
duration: 12
outputs: {coverage_every: 2, trajectory_hz: 2}
"""


def write(tmp_path, text, name="small.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def content(folder):
    runs = pd.read_parquet(folder / "runs.parquet")
    runs = runs[[c for c in runs.columns if not c.endswith("_wall_s")]]
    return runs, pd.read_parquet(folder / "coverage.parquet"), pd.read_parquet(folder / "trajectories.parquet")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    config = write(tmp, SMALL)
    counts, out = run_sweep(config, out=tmp / "one", workers=1, progress=False, log=lambda *a: None)
    return config, out, counts


def test_sweep_writes_every_output(reference):
    config, out, counts = reference
    assert counts == {"runs": 12, "computed": 12, "reused": 0, "failed": 0}
    for name in ("runs.parquet", "coverage.parquet", "trajectories.parquet", "summary.csv", "paired.csv",
                 "manifest.json"):
        assert (out / name).exists(), name
    assert list((out / "plots").glob("coverage_*.png"))
    runs = pd.read_parquet(out / "runs.parquet")
    assert list(runs.columns) == RUNS_SCHEMA.names
    assert runs["run_id"].is_unique and list(runs["run_id"]) == sorted(runs["run_id"])
    assert set(runs["world"]) == {"empty_room", "random"}
    assert runs.loc[runs["world"] == "empty_room", "world_seed"].isna().all()
    assert (runs["status"] == "ok").all() and runs["success"].isna().all()
    assert runs["sim_time_s"].round(3).eq(12.0).all()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["counts"]["computed"] == 12 and manifest["status"] == "complete"
    assert {"numpy", "pymunk", "shapely", "geos", "git_commit", "cpu"} <= set(manifest["provenance"])


def test_algorithms_meet_the_same_worlds_and_starts(reference):
    _, out, _ = reference
    runs, _, traj = content(out)
    first = traj.groupby("run_id").first().join(runs.set_index("run_id")[["algorithm", "condition", "world_seed",
                                                                        "world_hash"]])
    for _, group in first.groupby(["condition", "world_seed"], dropna=False):
        assert group["world_hash"].nunique() == 1
        assert group[["x", "y", "theta"]].nunique().max() == 1


def test_an_algorithm_entry_overrides_the_sensors_and_its_runs_are_distinct(tmp_path):
    two = SMALL.replace("  - {name: zigzag, params: {speed: 4.0}}",
                        "  - {name: zigzag, sensors: {odometry_noise: 0.05}, label: zigzag-slip}\n  - zigzag")
    runs = expand(load_config(write(tmp_path, two + "sensors: {odometry_noise: 0.01}\n")))
    noise = {r.algorithm.label: r.sensors["odometry_noise"] for r in runs}
    assert noise == {"random": 0.01, "zigzag": 0.01, "zigzag-slip": 0.05}
    assert len({r.run_id for r in runs}) == len(runs)
    plain = expand(load_config(write(tmp_path, SMALL, "plain.yaml")))  # no override: the ids stay as they were
    same = expand(load_config(write(tmp_path, SMALL.replace("params: {speed: 4.0}}", "params: {speed: 4.0}, "
                                                            "sensors: {}}"), "empty.yaml")))
    assert [r.run_id for r in plain] == [r.run_id for r in same]


def test_run_ids_ignore_how_a_run_is_executed(tmp_path):
    a = write(tmp_path, SMALL)
    b = write(tmp_path, SMALL.replace("name: small", "name: renamed"), "other.yaml")
    ids = lambda p: [r.run_id for r in expand(load_config(p))]
    assert ids(a) == ids(b)
    c = write(tmp_path, SMALL.replace("duration: 12", "duration: 13"), "longer.yaml")
    assert set(ids(a)).isdisjoint(ids(c))


def test_same_tables_with_two_workers_and_after_a_resume(reference, tmp_path):
    config, out, _ = reference
    two = tmp_path / "two"
    run_sweep(config, out=two, workers=2, progress=False, log=lambda *a: None)
    for x, y in zip(content(out), content(two)):
        pd.testing.assert_frame_equal(x, y)
    # Resume: delete some finished runs and the tables, then resume.
    parts = sorted((two / ".runs").glob("*.npz"))
    for p in parts[:5]:
        p.unlink()
    (two / "runs.parquet").unlink()
    counts, _ = run_sweep(config, out=two, workers=1, resume=True, progress=False, log=lambda *a: None)
    assert counts["computed"] == 5 and counts["reused"] == 7
    for x, y in zip(content(out), content(two)):
        pd.testing.assert_frame_equal(x, y)


def test_an_existing_folder_is_refused_without_resume_or_overwrite(reference, capsys):
    config, out, _ = reference
    code = main(["sweep", str(config), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "already exists" in err and len(err.strip().splitlines()) == 1


def test_resume_refuses_a_changed_config(reference, tmp_path, capsys):
    config, out, _ = reference
    changed = write(tmp_path, SMALL.replace("seeds: 2", "seeds: 3"), "small.yaml")
    code = main(["sweep", str(changed), "--out", str(out), "--resume", "--no-progress"])
    assert code == 2 and "config changed" in capsys.readouterr().err


def test_a_failing_run_is_recorded_and_the_rest_completes(tmp_path, capsys):
    config = write(tmp_path, """
        name: failing
        algorithms: [random, "tests.plugins.broken:Broken", "tests.plugins.broken:NanWheels"]
        worlds: [empty_room]
        duration: 3
    """)
    code = main(["sweep", str(config), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"])
    assert code == 1
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert sorted(runs["status"]) == ["failed", "failed", "ok"]
    errors = " | ".join(runs.loc[runs["status"] == "failed", "error"])
    assert "RuntimeError: controller bug" in errors and "wheel speeds must be finite" in errors


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("", "empty"),
        ("algorithms: [random", "invalid YAML"),
        ("algorithms: {random: 1}\nworlds: [empty_room]", "algorithms: expected a non-empty list"),
        ("algorithms: [random]\nworlds: [empty_room]\ndurations: 5", "did you mean 'duration'"),
        ("algorithms: [randm]\nworlds: [empty_room]", "did you mean 'random'"),
        ("algorithms: [random]\nworlds: [emptyroom]", "did you mean 'empty_room'"),
        ("algorithms: [random]\nworlds: [empty_room]\nduration: -3", "duration"),
        ("algorithms: [random]\nworlds: [empty_room]\nduration: .nan", "duration"),
        ("algorithms: [random]\nworlds: [{random: {size: [200, 5]}}]", "size"),
        ("algorithms: [{name: random, params: {speed: fast}}]\nworlds: [empty_room]", "speed"),
        ("algorithms: [random]\nworlds: [{file: missing.geojson}]", "missing.geojson"),
        ("algorithms: !!python/object/apply:os.system [echo hi]\nworlds: [empty_room]", "invalid YAML"),
        ("algorithms: [random]\nworlds: [empty_room]\nseeds: 1000\nduration: 2000000", "--force"),
        ("algorithms: [{name: random, sensors: {odometry_nois: 0.1}}]\nworlds: [empty_room]", "odometry_noise"),
        ("algorithms: [{name: random, sensors: {odometry_noise: -1}}]\nworlds: [empty_room]", "odometry_noise"),
    ],
)
def test_bad_configs_are_one_line_exit_2_and_write_nothing(text, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, text, "bad.yaml")
    code = main(["sweep", str(path), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert fragment in err and "bad.yaml" in err or fragment == "--force", err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_check_validates_and_estimates_without_writing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, SMALL)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "12 runs" in out and "MB" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.yaml"]


def test_the_estimate_counts_control_steps_and_the_physics_backend(tmp_path):
    """Halving the control step nearly doubles the estimated time (sensors and controllers run
    per step; the physics sub-steps per simulated second); the kinematic backend costs less."""
    from navbench.sweep import check

    def wall(extra):  # the steps' estimate; the set-up is measured, so it varies with the machine's load
        cost = check(write(tmp_path, SMALL + extra, name=f"c{len(extra)}.yaml"), workers=1)[2]
        assert 0 < cost.setup_seconds < cost.wall_seconds
        return cost.wall_seconds - cost.setup_seconds

    base = wall("physics: pymunk\n")  # rel: the controllers' resets (tens of us) do not scale with the steps
    assert wall("physics: pymunk\ndt: 0.016\n") == pytest.approx(1.65 * base, rel=1e-3)
    assert wall("physics: pymunk\ndt: 0.001\n") == pytest.approx((0.35 * 4 + 0.65 * 32) * base, rel=1e-3)  # 1 ms sub-steps: 4x as many
    assert base > wall("physics: kinematic\n") > 0.7 * base
    assert base > wall("") > 0.7 * base  # the default, hybrid


def test_the_estimate_charges_small_batches_their_per_robot_cost(tmp_path):
    """A sweep packed into one-world batches (a --quick one) costs far more per robot-second than
    one packed into full batches: the estimate follows the batches the sweep will make."""
    from navbench.sweep import estimate
    from navbench.sweep.config import expand, load_config

    config = load_config(write(tmp_path, "algorithms: [random]\nworlds: [{scenario: empty_room, seeds: 128}]\n"
                                         "duration: 60\ntask: coverage\n"))
    runs = expand(config)
    full = estimate(config, runs, workers=1)
    lone = estimate(config, runs[:1], workers=1)
    assert lone.wall_seconds / lone.robot_seconds > 4 * full.wall_seconds / full.robot_seconds


def test_shipped_configs_are_valid(capsys):
    from pathlib import Path

    configs = sorted(Path(__file__).resolve().parents[1].glob("configs/*.yaml"))
    assert configs
    for path in configs:
        assert main(["check", str(path), "--quick"]) == 0, capsys.readouterr().err


def test_report_rebuilds_the_tables(reference, tmp_path):
    _, out, _ = reference
    before = (out / "summary.csv").read_text()
    (out / "summary.csv").unlink()
    proc = subprocess.run([sys.executable, "-m", "navbench", "report", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (out / "summary.csv").read_text() == before


def test_a_sweep_killed_with_sigkill_resumes_to_the_same_tables(reference, tmp_path):
    import signal
    import time

    config, out, _ = reference
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "navbench", "sweep", str(config), "--out", str(killed), "--workers", "1",
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    finished = lambda: len(list((killed / ".runs").glob("[!.]*.npz")))  # a killed write leaves a hidden .tmp
    while time.time() < deadline and finished() < 1:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stored = finished()
    assert 1 <= stored < 12, "the kill must land mid-sweep"
    assert not (killed / "runs.parquet").exists()
    resumed = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{12 - stored} computed, {stored} reused" in resumed.stdout
    for x, y in zip(content(out), content(killed)):
        pd.testing.assert_frame_equal(x, y)


def test_replay_reproduces_a_row_and_detects_a_tampered_one(reference, tmp_path, capsys):
    import shutil

    _, out, _ = reference
    runs = pd.read_parquet(out / "runs.parquet")
    run_id = runs.loc[runs["world"] == "random", "run_id"].iloc[0]
    assert main(["replay", str(out), run_id, "--plot", str(tmp_path / "r.png"), "--animate", str(tmp_path / "r.gif"),
                 "--fps", "5", "--speed", "2"]) == 0
    assert "reproduced exactly" in capsys.readouterr().out
    assert (tmp_path / "r.png").exists()
    from PIL import Image

    with Image.open(tmp_path / "r.gif") as gif:  # 12 s, a frame every 0.4 s
        assert gif.n_frames == 31 and gif.size[0] == 480
    tampered = tmp_path / "tampered"
    shutil.copytree(out, tampered)
    row = runs["run_id"] == run_id
    runs.loc[row, "path_length_m"] += 0.01
    runs.to_parquet(tampered / "runs.parquet", index=False)
    assert main(["replay", str(tampered), run_id]) == 1
    said = capsys.readouterr().out
    assert "NOT reproduced" in said and "last digits" not in said  # a changed result
    runs.loc[row, "path_length_m"] = runs.loc[row, "path_length_m"] * (1 + 1e-13) - 0.01
    runs.to_parquet(tampered / "runs.parquet", index=False)
    assert main(["replay", str(tampered), run_id]) == 1
    said = capsys.readouterr().out
    assert "NOT reproduced" in said and "last digits" in said  # rounding, as on another CPU
    assert main(["replay", str(out), "0000"]) == 2


def test_replay_of_a_folder_from_an_older_metric_version_says_which(reference, tmp_path, capsys):
    import shutil

    from navbench.metrics import METRICS_VERSION

    _, out, _ = reference
    old = tmp_path / "old"
    shutil.copytree(out, old)
    manifest = json.loads((old / "manifest.json").read_text())
    assert manifest["provenance"]["metrics_version"] == METRICS_VERSION
    del manifest["provenance"]["metrics_version"]  # as folders from before versions were recorded
    (old / "manifest.json").write_text(json.dumps(manifest))
    runs = pd.read_parquet(old / "runs.parquet")
    runs["stack"] = "0ld57ack0000"  # a digest of the older stack (the metric version is part of it)
    runs.to_parquet(old / "runs.parquet", index=False)
    assert main(["replay", str(old), runs["run_id"].iloc[0]]) == 1
    printed = capsys.readouterr().out
    assert "NOT reproduced" in printed and f"metric version 1; this navbench computes version {METRICS_VERSION}" in printed
    assert main(["replay", str(out), runs["run_id"].iloc[0]]) == 0
    assert "metric version" not in capsys.readouterr().out


def test_the_dask_executor_gives_the_same_tables(reference, tmp_path):
    from distributed import LocalCluster

    config, out, _ = reference
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        counts, folder = run_sweep(config, out=tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address,
                                   progress=False, log=lambda *a: None)
    assert counts["computed"] == 12
    for x, y in zip(content(out), content(folder)):
        pd.testing.assert_frame_equal(x, y)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["executor"]["name"] == "dask"


def test_an_unreachable_scheduler_is_a_one_line_error(reference, tmp_path, capsys):
    config, _, _ = reference
    code = main(["sweep", str(config), "--out", str(tmp_path / "x"), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
    assert main(["sweep", str(config), "--out", str(tmp_path / "y"), "--executor", "slurm"]) == 2


def test_report_warns_when_stacks_are_mixed(reference, tmp_path):
    import shutil

    from navbench.sweep import report

    _, out, _ = reference
    mixed = tmp_path / "mixed"
    shutil.copytree(out, mixed)
    runs = pd.read_parquet(mixed / "runs.parquet")
    assert runs["stack"].nunique() == 1
    runs.loc[0, "stack"] = "other-stack"
    runs.to_parquet(mixed / "runs.parquet", index=False)
    lines = []
    report(mixed, log=lines.append)
    assert any("different software stacks" in line for line in lines)
    lines.clear()
    report(out, log=lines.append)
    assert not any("different software stacks" in line for line in lines)


def test_an_output_folder_that_cannot_be_written_is_refused(reference, tmp_path, capsys):
    config, _, _ = reference
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code = main(["sweep", str(config), "--out", str(blocker / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    code = main(["sweep", str(config), "--out", str(blocker), "--no-progress"])
    assert code == 2 and "not a folder" in capsys.readouterr().err


def test_runs_are_packed_into_engine_batches_by_sensors(tmp_path):
    """Algorithms that compute the same sensors share batches; sizes are even, capped, deterministic."""
    from navbench.sweep.executors import make_batches
    from navbench.sweep.runner import engine_key

    config = load_config(write(tmp_path, """
        name: packing
        algorithms: [random, zigzag, spiral, braitenberg_lidar]
        worlds: [{random: {size: [2.0, 2.0], clutter: 0.1}, world_seeds: 10}]
        seeds: 3
        duration: 5
        task: coverage
    """))
    runs = expand(config)
    batches = make_batches(runs, batch_size=64, workers=1)
    assert sorted(r.run_id for b in batches for r in b) == sorted(r.run_id for r in runs)
    assert all(len({engine_key(r) for r in b}) == 1 for b in batches)
    ir_batches = [b for b in batches if b[0].algorithm.name != "braitenberg_lidar"]
    assert len({r.algorithm.name for r in ir_batches[0]}) > 1  # vacuum algorithms mixed in one engine batch
    assert max(len(b) for b in batches) <= 64 and max(len(b) for b in ir_batches) - min(len(b) for b in ir_batches) <= 1
    assert len(batches) >= 2  # two per worker
    assert len(make_batches(runs, batch_size=64, workers=2)) >= 4
    assert [[r.run_id for r in b] for b in make_batches(runs[::-1], 64, 1)] == [[r.run_id for r in b] for b in batches]


def test_a_world_condition_may_have_its_own_episode_seeds(tmp_path):
    config = load_config(write(tmp_path, """
        name: seeds
        algorithms: [random]
        worlds:
          - {scenario: empty_room, seeds: 5}
          - {random: {size: [2.0, 2.0]}, world_seeds: 3}
        seeds: 2
        duration: 5
    """))
    runs = expand(config)
    by_world = {}
    for r in runs:
        by_world.setdefault(r.world.label, set()).add((r.world_seed, r.seed))
    assert by_world["empty_room"] == {(None, s) for s in range(5)}
    assert len(by_world["random 2x2 clutter 0.15"]) == 3 * 2
    assert len(expand(config, quick=True)) == 1 + 2  # quick: one seed each, two random worlds (the default)


def test_paired_differences_pair_fixed_world_runs_by_seed():
    """A fixed world has no world seed: its runs pair by episode seed (pandas' string dtype once made them one pair)."""
    from navbench.sweep.summary import paired_table

    runs = pd.DataFrame({"status": "ok", "condition": "empty_room", "world_hash": "h", "world_seed": None,
                         "seed": [0, 1, 2, 0, 1, 2], "algorithm": ["a"] * 3 + ["b"] * 3,
                         "coverage": [0.5, 0.6, 0.7, 0.1, 0.2, 0.3]})
    runs["world_seed"] = runs["world_seed"].astype("Int64")
    row = paired_table(runs, metrics=("coverage",)).iloc[0]
    assert row["n_pairs"] == 3
    assert row["median_diff"] == pytest.approx(0.4)


@pytest.mark.parametrize("extra,dt,physics,algorithm", [("dt: 0.064", 0.064, "hybrid", "random"),
                                                       ("physics: kinematic", 0.032, "kinematic", "constant")])
def test_a_configs_control_step_and_physics_reach_the_engine(tmp_path, extra, dt, physics, algorithm):
    """Each run steps at the config's dt on its physics (hybrid by default, named in the config's record).

    ``random`` turns at the control rate; ``constant`` drives into the wall, where the backends differ.
    """
    from navbench.episode import Episode, run_episode
    from navbench.sweep.runner import run_batch
    from navbench.world.scenarios import scenario

    text = f"""
        name: step
        algorithms: [{algorithm}]
        worlds: [{{scenario: dense}}]
        duration: 40
    """
    plain, changed = load_config(write(tmp_path, text)), load_config(write(tmp_path, text + f"    {extra}\n", "b.yaml"))
    (run,), (default_run,) = expand(changed), expand(plain)
    assert (run.dt, run.physics) == (dt, physics) and run.run_id != default_run.run_id
    assert changed.hash != plain.hash and plain.resolved["physics"] == plain.physics == "hybrid"
    from navbench.sweep.config import run_identity

    identity = run_identity(run.algorithm, run.world, None, 0, 40.0, changed)
    assert ("substep_s" in identity) == (dt != 0.032)  # runs at other steps once ran at 32 ms: never reused
    (record,) = run_batch([run])
    direct = run_episode(Episode(algorithm, scenario("dense"), duration=40.0, dt=dt, physics=physics))
    assert record.row["path_length_m"] == direct.metrics["path_length_m"]
    assert record.row["final_x"] == direct.metrics["final_pose"][0]
    (default_record,) = run_batch([default_run])
    assert record.row["final_x"] != default_record.row["final_x"]


def test_pymunk_runs_keep_the_ids_they_had_before_hybrid_became_the_default(tmp_path):
    """A config or manifest that names no physics meant pymunk: ``physics: pymunk`` gives the hash and
    ids of the same config without the key, and every committed reference rebuilds, identity checked, on
    the physics its manifest names (pymunk where it names none: computed before hybrid became the default)."""
    from pathlib import Path

    from navbench.sweep.config import run_identity
    from navbench.sweep.replay import rebuild_run

    pinned = load_config(write(tmp_path, SMALL + "physics: pymunk\n"))
    assert "physics" not in pinned.resolved and {r.physics for r in expand(pinned)} == {"pymunk"}
    run = expand(pinned)[0]
    identity = run_identity(run.algorithm, run.world, run.world_seed, run.seed, run.duration, pinned)
    assert "physics" not in identity
    configs = {f: json.loads((f / "manifest.json").read_text())["config"]
               for f in sorted((Path(__file__).parents[1] / "results" / "reference").iterdir())}
    references = {f: c.get("physics", "pymunk") for f, c in configs.items() if c.get("mode") != "grid"}
    assert len(references) >= 5
    for folder, physics in references.items():
        ids = pd.read_parquet(folder / "runs.parquet", columns=["run_id"])["run_id"]
        for run_id in ids.iloc[:: max(1, len(ids) // 5)]:
            assert rebuild_run(folder, run_id)[0].physics == physics


def test_an_unknown_physics_is_a_one_line_error(tmp_path, capsys):
    path = write(tmp_path, "algorithms: [random]\nworlds: [empty_room]\nphysics: kinematc\n", "bad.yaml")
    assert main(["sweep", str(path), "--no-progress", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.yaml: physics" in err and "did you mean 'kinematic'" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_long_tables_are_streamed_in_row_groups_with_the_same_content(tmp_path):
    """The series tables are written a row group at a time; how they are split never changes the table."""
    import pyarrow.parquet as pq

    from navbench.sweep.storage import TRAJECTORY_SCHEMA, write_series

    rng = np.random.default_rng(0)
    series = [(f"run{i:02d}", rng.random((int(rng.integers(0, 7)), 4))) for i in range(12)]
    write_series(tmp_path / "one.parquet", series, TRAJECTORY_SCHEMA)
    write_series(tmp_path / "many.parquet", series, TRAJECTORY_SCHEMA, rows_per_group=5)
    one, many = pd.read_parquet(tmp_path / "one.parquet"), pd.read_parquet(tmp_path / "many.parquet")
    assert pq.ParquetFile(tmp_path / "many.parquet").num_row_groups > 3
    assert one.equals(many) and len(one) == sum(len(a) for _, a in series)
    expected = np.concatenate([a for _, a in series])
    assert np.array_equal(many[["t", "x", "y", "theta"]].to_numpy(), expected)
    assert list(many["run_id"]) == [rid for rid, a in series for _ in range(len(a))]
    write_series(tmp_path / "empty.parquet", [], TRAJECTORY_SCHEMA)
    assert pd.read_parquet(tmp_path / "empty.parquet").columns.tolist() == TRAJECTORY_SCHEMA.names


def test_one_conditions_series_are_read_in_batches_with_the_same_rows(tmp_path):
    from navbench.sweep.storage import TRAJECTORY_SCHEMA, read_series, write_series

    rng = np.random.default_rng(1)
    series = [(f"run{i:02d}", rng.random((int(rng.integers(0, 9)), 4))) for i in range(40)]
    write_series(tmp_path / "t.parquet", series, TRAJECTORY_SCHEMA, rows_per_group=16)
    full = pd.read_parquet(tmp_path / "t.parquet")
    wanted = {f"run{i:02d}" for i in range(0, 40, 3)} | {"not-a-run"}
    got = read_series(tmp_path / "t.parquet", wanted, batch_rows=5)
    expected = full[full["run_id"].isin(wanted)].reset_index(drop=True)
    assert isinstance(got["run_id"].dtype, pd.CategoricalDtype)
    assert got["run_id"].astype(str).tolist() == expected["run_id"].tolist()
    assert np.array_equal(got[["t", "x", "y", "theta"]].to_numpy(), expected[["t", "x", "y", "theta"]].to_numpy())
    assert read_series(tmp_path / "t.parquet", {"none"}).empty


@pytest.mark.parametrize("damage", ["manifest_truncated", "manifest_not_json", "manifest_binary",
                                    "runs_truncated", "coverage_truncated", "trajectories_truncated"])
def test_corrupt_manifests_and_tables_are_one_line_errors(reference, damage, tmp_path, capsys):
    import shutil

    config, out, _ = reference
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    name = {"manifest": "manifest.json"}.get(damage.split("_")[0], f"{damage.split('_')[0]}.parquet")
    data = (broken / name).read_bytes()
    (broken / name).write_bytes({"truncated": data[: len(data) // 2], "not": b"[1, 2", "binary": b"\xff\xfe{"}
                                [damage.split("_")[1]])
    run_id = pd.read_parquet(out / "runs.parquet")["run_id"].iloc[0]
    commands = [["report", str(broken)], ["replay", str(broken), run_id]]
    if name == "manifest.json":
        commands.append(["sweep", str(config), "--out", str(broken), "--resume", "--no-progress"])
    if name in ("coverage.parquet", "trajectories.parquet"):
        commands = commands[:1]  # replay reads neither series table
    for table in ("summary.csv", "paired.csv"):  # what report would rewrite, made distinguishable
        (broken / table).write_text("stale\n")
    before = {p: p.read_bytes() for p in broken.rglob("*") if p.is_file()}
    for argv in commands:
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert str(broken) in err, err
        after = {p: p.read_bytes() for p in broken.rglob("*") if p.is_file()}
        assert after == before, f"{argv} wrote before failing"  # an error leaves nothing behind


def test_replay_of_a_grid_mode_folder_is_a_one_line_error(tmp_path, capsys):
    path = write(tmp_path, "mode: grid\nname: g\nseeds: 1\nmax_steps: 2000\n", "g.yaml")
    counts, out = run_sweep(path, out=tmp_path / "g", progress=False, log=lambda *a: None)
    run_id = pd.read_parquet(out / "runs.parquet")["run_id"].iloc[0]
    assert main(["replay", str(out), run_id]) == 2
    err = capsys.readouterr().err
    assert "grid-mode" in err and len(err.strip().splitlines()) == 1


def test_check_computes_no_shortest_path_for_a_sweep_without_a_goal_task(tmp_path, monkeypatch):
    """The set-up estimate times the shortest path only where a run needs it: a coverage sweep's
    worlds have goals, but on a large map the path alone can take many minutes."""
    import navbench.metrics.navigation as navigation
    from navbench.sweep import check

    def refuse(*args, **kwargs):
        raise AssertionError("check computed a shortest path no run of the sweep needs")

    monkeypatch.setattr(navigation, "shortest_path_length", refuse)
    config = write(tmp_path, "name: cov\nalgorithms: [random]\nworlds: [{random: {size: [1.5, 1.5]}}]\n"
                             "task: coverage\nduration: 4\n", name="cov.yaml")
    assert check(config, workers=1)[2].setup_seconds > 0


@pytest.mark.parametrize("provenance, expected", [({"metrics_version": 2}, 2), ({}, 1), ([1], 1),
                                                  ({"metrics_version": "x"}, None), ({"metrics_version": 1.5}, None)])
def test_a_manifest_s_metric_version_is_read_or_refused_in_one_line(tmp_path, provenance, expected):
    """A hand-edited provenance is a ReplayError (one line), never an AttributeError or ValueError."""
    from navbench.sweep.replay import ReplayError, metrics_version

    (tmp_path / "manifest.json").write_text(json.dumps({"config": {}, "provenance": provenance}))
    if expected is None:
        with pytest.raises(ReplayError, match="metrics_version"):
            metrics_version(tmp_path)
    else:
        assert metrics_version(tmp_path) == expected


def test_a_run_of_an_algorithm_entry_with_its_own_sensors_replays(tmp_path):
    """Replay rebuilds the entry's sensors (over the config's) as expand does: its identity matches
    and the run reproduces (without them: 'identity mismatch')."""
    from navbench.sweep.replay import replay

    path = write(tmp_path, "name: own\nalgorithms: [{name: random, sensors: {odometry_noise: 0.02}}]\n"
                           "worlds: [empty_room]\nsensors: {ir_noise: 0.1}\nduration: 1\n", name="own.yaml")
    run_sweep(path, out=tmp_path / "out", workers=1, progress=False, log=lambda *a: None)
    (run,) = expand(load_config(path))
    rebuilt, _, diffs = replay(tmp_path / "out", run.run_id)
    assert rebuilt.sensors == {"ir_noise": 0.1, "odometry_noise": 0.02} and diffs == {}


def test_the_regenerated_references_replay_exactly(capsys):
    """`navbench replay` reproduces a committed reference's row on this stack: the quickest run (by simulated
    time) of each reference computed on the current metric version, where it is short enough for the suite."""
    from pathlib import Path

    from navbench.metrics import METRICS_VERSION

    root = Path(__file__).parents[1] / "results" / "reference"
    checked = 0
    for folder in sorted(root.iterdir()):
        manifest = json.loads((folder / "manifest.json").read_text())
        if manifest["config"].get("mode") == "grid" or manifest["provenance"].get("metrics_version") != METRICS_VERSION:
            continue
        runs = pd.read_parquet(folder / "runs.parquet", columns=["run_id", "sim_time_s"])
        quickest = runs.sort_values(["sim_time_s", "run_id"]).iloc[0]
        if quickest.sim_time_s > 300:
            continue
        assert main(["replay", str(folder), quickest.run_id]) == 0, capsys.readouterr()
        checked += 1
    assert checked >= 2


def test_goal_runs_stored_with_coverage_numbers_give_the_tables_of_runs_computed_now(tmp_path, monkeypatch):
    """Older code measured coverage in every run: a goal run's stored part with coverage numbers and a
    coverage series must give the same runs, coverage and summary tables as the part written now
    (the coverage metrics not measured: NaN, n = 0), and replay must not count them as a mismatch."""
    import shutil

    from navbench.metrics import COVERAGE_METRICS
    from navbench.sweep import plots
    from navbench.sweep.replay import replay
    from navbench.sweep.storage import RunStore, write_tables

    plotted = []  # the coverage series each report plots (the plots themselves cost seconds)
    monkeypatch.setattr(plots, "write_plots", lambda out, runs, coverage, traj, pool=None: plotted.append(coverage) or [])

    path = write(tmp_path, "name: mixed\nalgorithms: [bug0, random]\nworlds: [{random: {size: [1.5, 1.5]}, world_seeds: [1000]}]\n"
                           "duration: 2\noutputs: {coverage_every: 1, trajectory_hz: 2}\n",
                 name="mixed.yaml")
    _, out = run_sweep(path, out=tmp_path / "now", workers=1, progress=False, log=lambda *a: None)
    runs = pd.read_parquet(out / "runs.parquet").set_index("task")
    assert runs.loc["goal", list(COVERAGE_METRICS)].isna().all() and runs.loc["coverage", "coverage"] > 0
    goal_id = runs.loc["goal", "run_id"]
    assert set(pd.read_parquet(out / "coverage.parquet")["run_id"]) == {runs.loc["coverage", "run_id"]}
    summary = pd.read_csv(out / "summary.csv").set_index(["algorithm", "metric"])
    assert (summary.loc[("bug0", list(COVERAGE_METRICS[:2]) + ["t_cov_10"]), "n"] == 0).all()
    assert summary.loc[("bug0", "t_cov_10"), "median"] != summary.loc[("bug0", "t_cov_10"), "median"]  # NaN
    assert summary.loc[("random", "t_cov_10"), "n"] == 1

    old = tmp_path / "old"
    shutil.copytree(out, old)
    store = RunStore(old)
    row = {**store.row(goal_id), **{k: 0.5 for k in COVERAGE_METRICS}}
    part = {"row": np.array(json.dumps(row)), "coverage": np.array([[0.0, 0.1], [2.0, 0.5]]),
            "trajectory": store.series(goal_id, "trajectory")}
    np.savez(store.parts / f"{goal_id}.npz", **part)
    write_tables(old, store, list(runs["run_id"]))
    assert main(["report", str(old)]) == 0
    for name in ("runs.parquet", "coverage.parquet", "trajectories.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / name), pd.read_parquet(old / name))
    assert (old / "summary.csv").read_text() == (out / "summary.csv").read_text()

    table = pd.read_parquet(old / "runs.parquet")  # runs and coverage tables written by older code
    table.loc[table["run_id"] == goal_id, list(COVERAGE_METRICS)] = 0.5
    table.to_parquet(old / "runs.parquet", index=False)
    series = pd.read_parquet(old / "coverage.parquet")
    series = pd.concat([series, pd.DataFrame({"run_id": [goal_id], "t": [0.0], "coverage": [0.5]})])
    series.to_parquet(old / "coverage.parquet", index=False)
    assert main(["report", str(old)]) == 0
    assert (old / "summary.csv").read_text() == (out / "summary.csv").read_text()
    assert len(plotted) == 3 and all(set(c["run_id"]) == {runs.loc["coverage", "run_id"]} for c in plotted)
    assert replay(old, goal_id)[2] == {}
    table.loc[table["run_id"] == goal_id, "path_length_m"] += 1e-9  # what it measures is still compared
    table.to_parquet(old / "runs.parquet", index=False)
    assert set(replay(old, goal_id)[2]) == {"path_length_m"}
