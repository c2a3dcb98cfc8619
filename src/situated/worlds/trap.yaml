# A world where the seed's controller cannot reach its goal: the whisker keeps
# turning it left, and it circles inside the walls until it gives up.
walls:
  - [[10, 51], [60, 51]]
  - [[30, 10], [30, 20]]
  - [[10, -1], [10, 20]]
  - [[10, 30], [10, 51]]
  - [[30, 30], [30, 40]]
  - [[10, -1], [60, -1]]
  - [[10, 30], [30, 30]]
  - [[10, 20], [30, 20]]
  - [[60, -1], [60, 51]]
locations:
  goal: [90, 25]
start: {x: 0, y: 25, heading: 90}
plan: [goal]
