# The study's vacuum experiment, done right: six coverage methods, simulated seconds,
# the study's empty 5 m x 5 m room and randomized cluttered rooms, many seeds.
name: vacuum
description: Coverage over time of the six vacuum methods (the study's table, with confidence intervals).
algorithms: [random, zigzag, spiral, snake, spiral_rect, snake_lanes]
worlds:
  - scenario: empty_room
    seeds: 10                       # episode seeds of this fixed world (the random rooms use 2 each)
  - random: {size: [5.0, 5.0], clutter: 0.1}
    world_seeds: 20
    label: clutter 0.10
  - random: {size: [5.0, 5.0], clutter: 0.2}
    world_seeds: 20
    label: clutter 0.20
seeds: 2
duration: 3600          # s: a perfect lawn-mower pattern needs ~45 min for 25 m2 with a 7.4 cm body
task: coverage
outputs:
  coverage_every: 10    # s between rows of coverage.parquet
  trajectory_hz: 1      # rows of trajectories.parquet per simulated second
quick:
  worlds: 2
  seeds: 1
  duration: 600
