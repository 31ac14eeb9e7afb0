"""The discrete grid mode: the study's 10 x 10 set-up, counted in steps."""

import pandas as pd
import pytest

from navbench import grid
from navbench.cli import main


@pytest.mark.parametrize("policy", grid.POLICIES)
def test_every_policy_moves_one_cell_per_step_and_visits_every_cell(policy):
    cells = grid.trajectory(policy, (10, 10), (0, 0), seed=3, max_steps=100_000)
    steps = [abs(r1 - r0) + abs(c1 - c0) for (r0, c0), (r1, c1) in zip(cells, cells[1:])]
    assert set(steps) == {1}
    assert all(0 <= r < 10 and 0 <= c < 10 for r, c in cells)
    assert len(set(cells)) == 100


def test_hand_computed_steps():
    snake = grid.episode_metrics("snake", (10, 10), (0, 0), (7, 0), seed=0, max_steps=1000)
    assert snake["steps_cov_100"] == 99 and snake["steps_cov_10"] == 9
    assert snake["steps_to_object"] == 7 * 10 + 9  # row 7 runs right to left
    spiral = grid.episode_metrics("spiral", (10, 10), (0, 0), (7, 0), seed=0, max_steps=1000)
    assert spiral["steps_to_object"] == 9 + 9 + 9 + 2  # top row, right column, bottom row, up the left
    assert spiral["steps_cov_100"] == 99


def test_random_policy_is_seeded_and_capped():
    a = grid.episode_metrics("random", (10, 10), (0, 0), (7, 0), seed=5, max_steps=100_000)
    b = grid.episode_metrics("random", (10, 10), (0, 0), (7, 0), seed=5, max_steps=100_000)
    c = grid.episode_metrics("random", (10, 10), (0, 0), (7, 0), seed=6, max_steps=100_000)
    assert a == b and a != c
    capped = grid.episode_metrics("random", (10, 10), (0, 0), (7, 0), seed=5, max_steps=50)
    assert capped["steps"] == 50 and pd.isna(capped["steps_cov_100"])


def test_grid_sweep_table(tmp_path, capsys):
    config = tmp_path / "g.yaml"
    config.write_text("mode: grid\ngrid: {size: [10, 10], object: [7, 0]}\nseeds: 5\n")
    assert main(["sweep", str(config), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "steps_to_object" in out and "snake" in out
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert len(runs) == 4 * 5 and runs["run_id"].is_unique
    assert main(["report", str(tmp_path / "out")]) == 0


@pytest.mark.parametrize("text,fragment", [
    ("mode: grid\ngrid: {object: [12, 0]}", "outside the 10 x 10 grid"),
    ("mode: grid\nalgorithms: [spirall]", "did you mean 'spiral'"),
    ("mode: grid\ngrids: {}", "did you mean 'grid'"),
    ("mode: lattice\nalgorithms: [random]\nworlds: [empty_room]", "unknown mode"),
])
def test_bad_grid_configs(text, fragment, tmp_path, capsys):
    config = tmp_path / "g.yaml"
    config.write_text(text)
    assert main(["check", str(config)]) == 2
    assert fragment in capsys.readouterr().err
