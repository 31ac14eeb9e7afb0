"""The study's own set-up: a discrete grid of cells, a robot moving one cell per step.

The study measured its four vacuum patterns on a 10 x 10 grid with the object
at cell (7, 0), in microseconds of wall clock. Here the same patterns are cell
policies and time is counted in steps, which is what the study's numbers
should have been: ``steps_cov_X`` is the first step at which X % of the cells
have been visited, ``steps_to_object`` the first step on the object's cell.

Policies (the robot starts on ``start``; a step moves to a 4-neighbour):

* ``random``: a uniformly random neighbour inside the grid (seeded);
* ``zigzag``: diagonal lanes, boustrophedon along the anti-diagonals (the
  study's "straight lines at a slight angle"), each diagonal move made as a
  column step then a row step;
* ``spiral``: the rectangular spiral from the outer edge inwards (the study's
  table: "starting from the outer edge and moving towards the center");
* ``snake``: boustrophedon along the rows (the typewriter pattern).

Deterministic policies take a shortest path (Manhattan moves) from each cell of
their visiting order to the next, so every step is one cell.
"""

from __future__ import annotations

import numpy as np

POLICIES = ("random", "zigzag", "spiral", "snake")
THRESHOLDS = (10, 20, 30, 40, 50, 60, 70, 80, 90, 95, 99, 100)


def visiting_order(policy, shape):
    """The cells (row, col) a deterministic policy aims at, in order."""
    rows, cols = shape
    if policy == "snake":
        return [(r, c if r % 2 == 0 else cols - 1 - c) for r in range(rows) for c in range(cols)]
    if policy == "zigzag":
        order = []
        for d in range(rows + cols - 1):
            cells = [(r, d - r) for r in range(rows) if 0 <= d - r < cols]
            order += cells if d % 2 == 0 else cells[::-1]
        return order
    if policy == "spiral":
        top, bottom, left, right = 0, rows - 1, 0, cols - 1
        order = []
        while top <= bottom and left <= right:
            order += [(top, c) for c in range(left, right + 1)]
            order += [(r, right) for r in range(top + 1, bottom + 1)]
            if top < bottom:
                order += [(bottom, c) for c in range(right - 1, left - 1, -1)]
            if left < right:
                order += [(r, left) for r in range(bottom - 1, top, -1)]
            top, bottom, left, right = top + 1, bottom - 1, left + 1, right - 1
        return order
    raise ValueError(f"unknown grid policy {policy!r} (one of {', '.join(POLICIES)})")


def _walk(a, b):
    """Cells after a, one step at a time, to b (columns first, then rows)."""
    (r, c), (r1, c1) = a, b
    path = []
    while c != c1:
        c += 1 if c1 > c else -1
        path.append((r, c))
    while r != r1:
        r += 1 if r1 > r else -1
        path.append((r, c))
    return path


def trajectory(policy, shape, start, seed, max_steps):
    """The cells visited at steps 0, 1, ... (start first), until every cell is visited or max_steps."""
    rows, cols = shape
    cells = [tuple(start)]
    if policy == "random":
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x67726964,)))
        seen = {cells[0]}
        moves = ((-1, 0), (1, 0), (0, -1), (0, 1))
        while len(seen) < rows * cols and len(cells) <= max_steps:
            r, c = cells[-1]
            options = [(r + dr, c + dc) for dr, dc in moves if 0 <= r + dr < rows and 0 <= c + dc < cols]
            cells.append(options[rng.integers(len(options))])
            seen.add(cells[-1])
        return cells
    for target in visiting_order(policy, shape):
        cells += _walk(cells[-1], target)
        if len(cells) > max_steps + 1:
            return cells[: max_steps + 1]
    return cells


def episode_metrics(policy, shape, start, target, seed, max_steps):
    """steps_cov_X for X in THRESHOLDS, steps_to_object and steps (NaN where never reached)."""
    cells = trajectory(policy, shape, start, seed, max_steps)
    total = shape[0] * shape[1]
    seen, first = set(), {}
    for step, cell in enumerate(cells):
        seen.add(cell)
        if cell == tuple(target) and "object" not in first:
            first["object"] = step
        for x in THRESHOLDS:
            if x not in first and len(seen) >= total * x / 100 - 1e-9:
                first[x] = step
    out = {f"steps_cov_{x}": float(first.get(x, np.nan)) for x in THRESHOLDS}
    out["steps_to_object"] = float(first.get("object", np.nan))
    out["steps"] = float(len(cells) - 1)
    return out
