# Obstacle avoidance: the study's lidar Braitenberg rule against the Webots IR baseline.
name: avoid
algorithms: [braitenberg_lidar, braitenberg_ir]
worlds:
  - scenario: dense
  - random: {size: [5.0, 5.0], clutter: 0.2}
    world_seeds: 10
    label: clutter 0.20
  - random: {size: [5.0, 5.0], clutter: 0.3}
    world_seeds: 10
    label: clutter 0.30
seeds: 3
duration: 600
task: avoid
quick: {worlds: 1, seeds: 1, duration: 60}
