# A sweep: each combination of world, plan, parameter values and seed is one episode
# (here 2 worlds x 1 plan x 3 x 2 values x 2 seeds = 24).
#   situated sweep examples/sweep.yaml -o results.parquet
# writes results.parquet (a row per episode) and results.png. See docs/batch.md.
worlds:
  - default                                  # a shipped world, or a world file
  - {generate: random_world, seed: 2}         # or office_floor or maze, with size: N
plans:
  - null                 # each world's own plan (a generated world's: all its locations)
parameters:              # each list is an axis of the grid
  straight_within: [5, 11, 20]
  whisker_length: [4, 6]
seeds: [0, 1]            # with start_jitter, each seed moves the start pose a little
start_jitter: 1.0
max_ticks: 5000
