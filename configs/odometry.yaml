# Bug2 with dead reckoning under wheel slip (after McGuire et al. 2019): success drops with drift.
name: odometry
algorithms:
  - {name: bug2, label: bug2-perfect}
  - {name: bug2, params: {localisation: odometry}, label: bug2-odometry}
worlds:
  - random: {size: [5.0, 5.0], clutter: 0.1}
    world_seeds: 20
    label: clutter 0.10
seeds: 2
duration: 900
task: goal
sensors: {odometry_noise: 0.02}
quick: {worlds: 2, seeds: 1, duration: 300}
