"""The README's Shuttle layer: a new top layer on the delivery robot's middle layer.

Run it with ``python examples/shuttle.py``. It prints the robot's nested repr
and how many ticks the four trips took::

    <Shuttle<middle<body>>> 260 ticks
"""

from situated import Layer, Point, Runner
from situated.delivery import DeliveryBody, MiddleLayer, Progress
from situated.delivery.scenario import load_scenario

class Shuttle(Layer[int, Progress, Point, int, None]):
    """Shuttle between two points; report how many trips are done."""

    def __init__(self, below, a: Point, b: Point):
        super().__init__(below)
        self.ends = (a, b)                         # state is made at reset, so any order works

    def initial_state(self) -> int:
        return 0                                   # trips completed

    def perceive(self, trips: int, progress: Progress) -> int:
        return trips + progress.arrived            # what the runner sees

    def command(self, trips: int, progress: Progress, _: None) -> Point:
        return self.ends[self.transition(trips, progress, None) % 2]

    def transition(self, trips: int, progress: Progress, _: None) -> int:
        return trips + progress.arrived

world = load_scenario("default").world
robot = Shuttle(MiddleLayer(DeliveryBody(world)), Point(50, 10), Point(100, 10))
runner = Runner(robot)
runner.run(3000, until=lambda trips: trips >= 4)
print(robot, runner.tick, "ticks")                # <Shuttle<middle<body>>> ... ticks
