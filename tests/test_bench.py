"""navbench bench runs end to end and reports what it measured (no timing thresholds: speed is
measured by `navbench bench` and benchmarks/, never asserted in unit tests)."""

import json

from navbench.cli import main


def test_bench_reports_scenarios_kernels_and_ratios(capsys):
    assert main(["bench", "--json", "--steps", "4", "--repeats", "1", "--no-sweep", "--no-backends", "--no-gym",
                 "--no-controllers", "--no-maps"]) == 0  # the map scenario: tests/test_maps.py
    out = json.loads(capsys.readouterr().out)
    assert set(out["scenarios"]) == {"lidar_1", "lidar_64", "vacuum_64"}
    assert out["scenarios"]["lidar_64"]["batch"] == 64
    assert {"physics", "ir", "ground", "coverage", "controller", "rng", "lidar"} <= set(out["kernels"]["lidar@64"])
    assert "lidar" not in out["kernels"]["vacuum@64"]
    assert all(v > 0 for v in out["ratios"].values())
    assert "lidar_64_step_over_kernel_sum" in out["ratios"]
    assert {"per_step_checks_over_budget", "room_100m_cpu_over_budget", "room_100m_memory_over_budget"} <= set(out["ratios"])
    assert 0 < out["checks"]["share"] < 1 and out["room_100m"]["peak_mb"] > 0


def test_bench_bad_input_is_one_line_exit_2(capsys, tmp_path):
    assert main(["bench", "--steps", "0"]) == 2
    assert main(["bench", "--sweep", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("navbench: error:") for line in err)


def test_backend_comparison_reports_both_backends_and_the_speedup(monkeypatch):
    from navbench import bench

    monkeypatch.setattr(bench, "BACKEND_ROWS", ((3, 1.0),))
    out = {"scenarios": {}, "ratios": {}}
    bench._compare_backends(out, steps=4, repeats=1, log=lambda *a: None)
    assert set(out["scenarios"]) == {"vacuum_3_pymunk", "vacuum_3_kinematic", "vacuum_3_hybrid"}
    assert out["ratios"]["vacuum_3_kinematic_speedup"] > 0 and out["ratios"]["vacuum_3_hybrid_speedup"] > 0
    assert bench.scenario_episodes("vacuum_3_kinematic", 2)[0].physics == "kinematic"
    assert bench.scenario_episodes("vacuum_3_hybrid", 2)[0].physics == "hybrid"


def test_sweep_benchmark_runs_navbench_sweep_in_its_own_process(tmp_path):
    """Scenario 4 runs `navbench sweep` as a user would, in a process of its own, and reports its
    runs, throughput and the peak memory of that process (and of its workers)."""
    import sys

    from navbench import bench

    config = tmp_path / "tiny.yaml"
    config.write_text("algorithms: [random, spiral]\nworlds: [{scenario: empty_room}]\nseeds: 2\nduration: 3\n")
    kept = tmp_path / "kept"
    res = bench.sweep_result(config, quick=False, workers=2, physics="pymunk", keep=kept / "pymunk")  # the baseline
    assert res["physics"] == "pymunk" and res["runs"] == 4 and res["failed"] == 0 and res["workers"] == 2
    assert res["real_time_factor"] > 0
    if sys.platform.startswith("linux"):
        assert res["peak_mb_main_process"] > 20 and res["peak_mb_per_worker"] > 20
    hybrid = bench.sweep_result(config, quick=False, workers=1, physics="hybrid", keep=kept / "hybrid")
    assert hybrid["physics"] == "hybrid" and hybrid["runs"] == 4 and hybrid["failed"] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept", "tiny.yaml"]  # the config's copy is gone
    moves = bench.headline_moves(kept / "pymunk", kept / "hybrid")  # coverage and collisions of 2 algorithms
    assert moves["rows"] == 4 and 0 <= moves["within"] <= 4 and len(moves["worst"]) == 4
    again = bench.sweep_result(config, quick=False, workers=1, physics="hybrid", keep=kept / "hybrid")  # overwritten
    assert again["runs"] == 4 and bench.headline_moves(kept / "hybrid", kept / "hybrid")["within"] == 4


def test_gym_timings_report_every_contender(monkeypatch):
    import pytest

    pytest.importorskip("gymnasium")
    from navbench import bench
    from navbench.gym import speed

    monkeypatch.setattr(speed, "BATCHES", (1, 3))
    out = {"ratios": {}}
    bench._gym(out, steps=4, repeats=1, log=lambda *a: None)
    assert set(out["gym"]["goal"]) == {"1", "3"}
    assert set(out["gym"]["avoid"]["3"]) == {"vector_env", "sync_vector_env", "engine"}
    for task in ("goal", "avoid", "coverage"):
        for key in (f"gym_{task}_env_over_engine@1", f"gym_{task}_vector_over_engine@3",
                    f"gym_{task}_vector_speedup_over_sync@3"):
            assert 0 < out["ratios"][key] < float("inf"), key


def test_coverage_controllers_are_timed_alone_in_scenario_3s_worlds():
    """Issue 17's bench item: each coverage controller the study mix lacks runs alone in the 64 worlds
    of scenario 3, and its step is reported against the mix's, in the same run."""
    from navbench import bench

    new = bench.new_coverage_controllers()
    assert {"roomba", "boustrophedon_online", "spiral_stc", "bcd"} <= set(new)
    assert not set(new) & set(bench.VACUUM_METHODS)
    res = bench.coverage_controller_result(steps=2, repeats=1, log=lambda *a: None, names=["roomba"],
                                           scenario="vacuum_6")  # bcd would plan each room, ~3-5 s
    assert set(res) == {"vacuum_6", "roomba"}
    assert res["vacuum_6"]["over_vacuum_64"] == 1.0
    assert all(r["step_ms"] > 0 and r["over_vacuum_64"] > 0 for r in res.values())
