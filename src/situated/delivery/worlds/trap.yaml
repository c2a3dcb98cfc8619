# A world where the seed's controller cannot reach its goal. The goal lies
# east, behind a walled room whose only door, a corridor, faces the start.
# The robot drives through the corridor to the room's east wall; the whisker
# turns it left off the wall, the goal turns it back, and it meets the wall
# again on its blind left side (the whisker points right) and crashes, at
# tick 101 (`situated run trap`). A controller that remembers the walls it
# has felt gets out: see docs/experiments/state.md.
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
