# A wall that closes the robot's way mid-leg: at tick 25, with the robot at
# (24, 0) heading straight east for the goal, a wall appears across its way.
# The whisker meets the wall at tick 31; the robot turns left along it, round
# its north end, and the goal turns it back: it arrives at tick 73
# (`situated run closing_wall`; docs/scenarios.md).
locations:
  goal: [60, 0]
start: {x: 0, y: 0, heading: 0}
plan: [goal]
events:
  - at: 25
    add_wall: {id: barrier, wall: [[35, -12], [35, 12]]}
