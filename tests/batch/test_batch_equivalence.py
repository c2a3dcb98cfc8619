"""The batched engine against the single-robot engine."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from situated import Point, Runner, Segment, World
from situated.batch import COMMANDS, Batch, EventKind, Outcome, RobotSpec, TieKind
from situated.batch.worlds import maze, office_floor
from situated.delivery import BodyConfig, MiddleConfig, delivery_robot, plan_finished
from situated.delivery.scenario import load_scenario
from situated.world import Pose
from strategies import location_maps, wall_lists


def single(world: World, spec: RobotSpec, ticks: int) -> tuple[Runner, list[object]]:
    """Run the single-robot engine as the CLI does."""
    saved = world.start
    world.start = spec.start or saved
    try:
        robot = delivery_robot(world, spec.plan, body=spec.body, middle=spec.middle)
        runner = Runner(robot)
        runner.run(min(ticks, spec.max_ticks), until=plan_finished)
    finally:
        world.start = saved
    return runner, [c for _, c in runner.boundary("body").commands.items()]


def compare(world: World, specs: list[RobotSpec], ticks: int = 3000) -> Batch:
    """Assert each robot's commands equal the single engine's up to its first tie, and its final pose."""
    batch = Batch(world, specs)
    batch.run(ticks, record_commands=True)
    for i, spec in enumerate(specs):
        runner, commands = single(world, spec, ticks)
        mine = [COMMANDS[c] for c in batch.commands[i].tolist() if c >= 0]
        tie = int(batch.tie_tick[i])
        if tie:
            assert mine[: tie - 1] == commands[: tie - 1]
            continue
        assert mine == commands
        assert batch.end_tick[i] in (runner.tick, 0)
        body = runner.body
        assert abs(batch.x[i] - body.x) <= 1e-9 and abs(batch.y[i] - body.y) <= 1e-9
        assert batch.heading[i] == body.heading and bool(batch.crashed[i]) == body.crashed
    return batch


@pytest.mark.parametrize("name", ["default", "trap"])
def test_shipped_worlds_match(name):
    """On both shipped worlds the batch takes the single engine's commands and ends on the same tick."""
    sc = load_scenario(name)
    plan = sc.plan or tuple(sorted(sc.world.locations))
    batch = compare(sc.world, [RobotSpec(plan, body=sc.body, middle=sc.middle)])
    assert batch.outcome[0] == (Outcome.DONE if name == "default" else Outcome.CRASHED)


def test_default_arrivals_are_the_seeds():
    """The default run's arrival events are o109, storage, o109, o103, each on the runner's tick."""
    sc = load_scenario("default")
    runner, _ = single(sc.world, RobotSpec(sc.plan), 5000)
    expected = [(r.arrived, t) for t, r in runner.boundaries[-1].percepts.items() if r.arrived]
    events = Batch.replicate(sc.world, sc.plan, 3).run_until_done()
    got = [(e.location, e.tick) for e in events.of(EventKind.ARRIVED) if e.robot == 1]
    assert got == expected


coords = st.integers(-30, 130).map(float)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    walls=wall_lists,
    locations=location_maps,
    data=st.data(),
)
def test_generated_worlds_match(walls, locations, data):
    """On hypothesis-generated worlds, plans and numbers, commands match until the first reported tie."""
    world = World([Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls], dict(locations.items()))
    names = sorted(locations)
    specs = []
    for _ in range(3):
        plan = tuple(data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=4)))
        body = BodyConfig(
            speed=data.draw(st.sampled_from([0.5, 1.0, 2.0])),
            turn=data.draw(st.sampled_from([10.0, 18.0, 25.5])),
            whisker_angle=data.draw(st.sampled_from([15.0, 30.0])),
            whisker_length=data.draw(st.sampled_from([3.0, 6.0])),
        )
        middle = MiddleConfig(
            straight_within=data.draw(st.sampled_from([5.0, 11.0, 20.0])),
            arrive_within=data.draw(st.sampled_from([2.0, 3.0])),
            give_up_after=data.draw(st.sampled_from([None, 50, 200])),
        )
        start = Pose(data.draw(st.floats(-5, 5)), data.draw(st.floats(-5, 5)), data.draw(st.floats(0, 359)))
        specs.append(RobotSpec(plan, 0, start, body, middle, max_ticks=600))
    compare(world, specs, ticks=600)


@pytest.mark.parametrize(
    "make",
    [
        lambda: office_floor(4, 4, seed=2),
        lambda: office_floor(6, 6, door=14.0, seed=5),
        lambda: maze(8, 8, seed=3),
    ],
)
def test_generated_floors_match(make):
    """In an office floor and a maze, robots from every room match the single engine."""
    world = make()
    names = sorted(world.locations)
    rng = np.random.default_rng(0)
    specs = []
    for i in range(8):
        p = world.locations[names[i]]
        plan = tuple(names[j] for j in rng.integers(len(names), size=3))
        specs.append(RobotSpec(plan, start=Pose(p.x, p.y, float(rng.integers(0, 360))), max_ticks=1500))
    compare(world, specs, ticks=1500)


def test_grouped_ticks_match_single_ticks():
    """Running k ticks per call ends in exactly the state of one tick per call."""
    sc = load_scenario("default")
    starts = [(float(x), 0.0, 90.0 + 18 * x) for x in range(-4, 4)]
    a = Batch.replicate(sc.world, sc.plan, 8, starts=starts)
    b = Batch.replicate(sc.world, sc.plan, 8, starts=starts)
    a.run(400)
    for _ in range(40):
        b.run(10)
    assert (a.x == b.x).all() and (a.y == b.y).all() and (a.end_tick == b.end_tick).all()


def test_stop_on_arrival_returns_on_its_tick():
    """With stop_on=ARRIVED, the call returns at the first arrival's tick with every robot at that tick."""
    sc = load_scenario("default")
    batch = Batch.replicate(sc.world, sc.plan, 4, starts=[(0, 0, 90), (1, 0, 90), (2, 0, 90), (3, 0, 90)])
    events = batch.run(1000, stop_on=EventKind.ARRIVED)
    arrivals = events.of(EventKind.ARRIVED)
    assert len(arrivals) >= 1 and batch.tick == int(arrivals.tick.min()) == int(arrivals.tick.max())
    reference = Batch.replicate(sc.world, sc.plan, 4, starts=[(0, 0, 90), (1, 0, 90), (2, 0, 90), (3, 0, 90)])
    reference.run(batch.tick)
    assert (reference.x == batch.x).all()


def test_scheduled_edit_is_seen_at_its_tick():
    """A location moved by a scheduled edit is reached at its new place, as in the single engine."""
    sc = load_scenario("default")
    world = sc.world

    def move(_: object) -> None:
        world.set_location("o109", (90.0, 30.0))

    batch = Batch(world, [RobotSpec(sc.plan)])
    batch.schedule(60, move)
    events = batch.run(5000, record_commands=True)
    assert [e.tick for e in events.of(EventKind.WORLD_EDITED)] == [60]
    reference = load_scenario("default").world
    robot = delivery_robot(reference, sc.plan)
    runner = Runner(robot)
    runner.run(59)
    reference.set_location("o109", (90.0, 30.0))
    runner.run(5000, until=plan_finished)
    commands = [c for _, c in runner.boundary("body").commands.items()]
    assert [COMMANDS[c] for c in batch.commands[0].tolist() if c >= 0] == commands


def test_timeout_is_an_event():
    """A robot that cannot finish times out at its tick limit."""
    world = World((), {"far": Point(1000.0, 0.0)}, Pose(0.0, 0.0, 0.0))
    batch = Batch(world, [RobotSpec(("far",), middle=MiddleConfig(give_up_after=None), max_ticks=40)])
    events = batch.run_until_done()
    assert [(e.kind, e.tick) for e in events] == [(EventKind.TIMED_OUT, 40)]
    assert batch.outcome[0] == Outcome.TIMED_OUT


def test_arrival_tie_is_reported():
    """A robot exactly the arrival distance from its goal reports a tie instead of passing silently."""
    world = World((), {"g": Point(0.0, 4.0)}, Pose(0.0, 0.0, 90.0))
    batch = Batch(world, [RobotSpec(("g",))])
    events = batch.run(5)
    ties = [e for e in events if e.kind is EventKind.TIE]
    assert ties and ties[0].tie is TieKind.ARRIVE and batch.tie_tick[0] == ties[0].tick == 2


def test_removed_location_is_an_error():
    """Removing a location a running robot still has to visit is a one-line error, as in the top layer."""
    from situated.errors import SituatedError

    world = load_scenario("default").world
    batch = Batch(world, [RobotSpec(("o109", "o103"))])
    batch.run(3)
    world.remove_location("o103")
    with pytest.raises(SituatedError, match="o103"):
        batch.run(3)
    assert math.isfinite(batch.x[0])


@pytest.mark.parametrize("offset", [-1e-4, -1e-6, -1e-8, 0.0, 1e-8, 1e-6, 1e-4])
@pytest.mark.parametrize("bearing", [11.0, -11.0, 180.0])
def test_goals_on_the_steering_thresholds_match(bearing, offset):
    """Goals on, and a hair either side of, the straight-ahead and behind thresholds steer as in the core."""
    angle = math.radians(90.0 + bearing + offset)
    world = World((), {"g": Point(50 * math.cos(angle), 50 * math.sin(angle))}, Pose(0.0, 0.0, 90.0))
    compare(world, [RobotSpec(("g",), max_ticks=200)], ticks=200)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    walls=wall_lists,
    locations=location_maps,
    heading=st.integers(0, 359),
    turn=st.sampled_from([1.0, 18.0, 90.0, 180.0, 359.0]),
    arrive=st.sampled_from([0.5, 3.0, 7.25]),
    data=st.data(),
)
def test_whole_degree_headings_match(walls, locations, heading, turn, arrive, data):
    """Whole-degree headings turned by whole degrees (kept as table indices) match the single engine."""
    world = World([Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls], dict(locations.items()))
    plan = tuple(data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=3)))
    start = Pose(data.draw(coords), data.draw(coords), float(heading))
    spec = RobotSpec(plan, 0, start, BodyConfig(turn=turn), MiddleConfig(arrive_within=arrive), max_ticks=400)
    compare(world, [spec], ticks=400)
