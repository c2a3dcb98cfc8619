# The trap, closing: the trap's room with its east wall missing, so the way
# to the goal is open, until the wall appears at tick 45 with the robot inside
# (at about (42.7, 27.7)). From then on the run is the trap's: the whisker
# turns the robot left off the new wall, the goal turns it back, and it meets
# the wall on its blind left side and crashes at tick 101
# (`situated run trap_closing`; docs/scenarios.md).
walls:
  - [[10, 51], [60, 51]]
  - [[30, 10], [30, 20]]
  - [[10, -1], [10, 20]]
  - [[10, 30], [10, 51]]
  - [[30, 30], [30, 40]]
  - [[10, -1], [60, -1]]
  - [[10, 30], [30, 30]]
  - [[10, 20], [30, 20]]
locations:
  goal: [90, 25]
start: {x: 0, y: 25, heading: 90}
plan: [goal]
events:
  - at: 45
    add_wall: {id: east, wall: [[60, -1], [60, 51]]}
