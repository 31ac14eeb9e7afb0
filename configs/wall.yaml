# Wall following: the study's left-hand rule and its right-hand twin.
name: wall
algorithms:
  - {name: wall_follow, label: left-hand}
  - {name: wall_follow, params: {side: right}, label: right-hand}
worlds:
  - scenario: wall_room
  - random: {size: [4.0, 4.0], clutter: 0.1}
    world_seeds: 10
    label: clutter 0.10
seeds: 3
duration: 600
task: wall
quick: {worlds: 1, seeds: 1, duration: 120}
