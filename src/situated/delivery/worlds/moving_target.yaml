# A moving target: the parcel rides a conveyor east along y = 40 and back,
# at half the robot's speed. The top layer sends the parcel's position down
# every tick, so the robot steers at where the parcel is now; it catches it
# at tick 98 and is back at the dock at tick 202
# (`situated run moving_target`; docs/scenarios.md).
walls:
  - [[20, 0], [30, 20]]
locations:
  parcel: [40, 40]
  dock: [0, 0]
start: {x: 0, y: 0, heading: 90}
plan: [parcel, dock]
events:
  - follow: {name: parcel, path: [[40, 40], [100, 40]], speed: 0.5, back_and_forth: true}
