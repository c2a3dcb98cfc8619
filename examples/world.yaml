# A small world of your own: a wall to go round, a wall to the north, a crate,
# and three named places. Load it with
#   situated run examples/world.yaml              # its own plan; writes path.png
#   situated serve examples/world.yaml            # watch and edit it live (extra: web)
# or, in Python, situated.delivery.scenario.load_scenario("examples/world.yaml").
# Every key is optional (docs/worlds.md lists them); units are the robot's
# own: it moves one unit a tick, and angles are degrees.

walls:                          # segments [[x0, y0], [x1, y1]]
  - [[40, -10], [40, 20]]       # between the dock and the lab; the way round is above y = 20
  - [[-10, 45], [90, 45]]       # the north wall
obstacles:                      # polygons, stored as their edges crate.0, crate.1, ...
  - name: crate
    corners: [[60, 5], [66, 5], [66, 11], [60, 11]]
locations:                      # named places a plan can visit
  dock: [0, 0]
  lab: [75, 15]
  kitchen: [20, 35]
start: {x: 0, y: 0, heading: 90}   # heading: 0 is east, counter-clockwise positive
plan: [lab, kitchen, dock]         # `situated run` follows this unless --plan says otherwise
robot:                          # the body's numbers (these are the book's)
  speed: 1                      # units moved per tick
  turn: 18                      # degrees turned per tick by left or right
  whisker_angle: 30             # degrees to the right of the heading
  whisker_length: 6
controller:                     # the middle layer's numbers
  straight_within: 11           # the seed's "arbitrary threshold of ±11°"
  arrive_within: 3.0            # the seed's close_enough distance
  give_up_after: 400            # ticks on one leg before giving up (null: never)
