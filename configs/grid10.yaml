# The study's own set-up: a 10 x 10 cell grid, the object at (7, 0), the four patterns as cell
# policies. The study timed it in microseconds of wall clock; here it is counted in steps.
name: grid10
mode: grid
grid: {size: [10, 10], start: [0, 0], object: [7, 0]}
algorithms: [random, zigzag, spiral, snake]
seeds: 100
max_steps: 100000
