"""The delivery robot end to end: the book's plan, the trap, and a world that changes."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Pose, Runner, Segment, World, check_body, check_hierarchy, check_layer
from situated.delivery import (
    BodyPercept,
    DeliveryBody,
    MiddleLayer,
    Progress,
    Steer,
    TopLayer,
    delivery_robot,
    plan_finished,
)
from situated.delivery.scenario import load_scenario
from situated.delivery.steering import heading_difference
from strategies import location_maps, wall_lists

PLAN = ("o109", "storage", "o109", "o103")


def default_run(**periods: int) -> tuple[TopLayer, Runner]:
    sc = load_scenario("default")
    top = delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle, **periods)
    runner = Runner(top)
    runner.run(5000, plan_finished)
    return top, runner


def arrivals(runner: Runner) -> list[str]:
    return [r.arrived for r in runner.boundaries[-1].percepts.data if r.arrived is not None]


def test_default_plan_visits_every_location_in_order_without_crashing():
    """The book's run visits o109, storage, o109 and o103, in that order, and never crashes."""
    top, runner = default_run()
    assert arrivals(runner) == list(PLAN)
    assert not top.body.crashed
    assert runner.report is not None and runner.report.done
    # and the whisker was used to get round the walls
    assert any(p.whisker for p in runner.boundary("body").percepts.data)


def test_trap_never_reaches_its_goal():
    """In the trap world the robot never arrives; the run ends by giving up or crashing."""
    sc = load_scenario("trap")
    top = delivery_robot(sc.world, sc.plan, body=sc.body, middle=sc.middle)
    runner = Runner(top)
    res = runner.run(3000, plan_finished)
    assert arrivals(runner) == []
    assert res.report is not None and (res.report.crashed or res.report.gave_up == "goal")
    assert res.ticks < 3000


def test_tick_semantics_of_arrival():
    """At the arrival tick, arrived is judged on the old goal and steer already heads for the new one."""
    _, runner = default_run()
    middle = runner.boundary("middle")
    body = runner.boundary("body")
    t = next(t for t, p in middle.percepts.items() if p.arrived)
    old, new = middle.commands[t - 1], middle.commands[t]
    p = body.percepts[t]
    assert math.hypot(old.x - p.x, old.y - p.y) < 3.0
    assert new != old
    d = heading_difference(math.degrees(math.atan2(new.y - p.y, new.x - p.x)), p.compass)
    expected = Steer.LEFT if p.whisker or d > 11 else Steer.RIGHT if d < -11 else Steer.STRAIGHT
    assert body.commands[t] is expected


def test_location_moved_mid_leg_is_reached_at_its_new_position():
    """Moving o109 while the robot heads for it makes the robot arrive at the new position."""
    sc = load_scenario("default")
    top = delivery_robot(sc.world, ["o109"])
    runner = Runner(top)
    runner.run(40)
    sc.world.set_location("o109", (60, 40))
    runner.run(2000, plan_finished)
    assert arrivals(runner) == ["o109"]
    end = runner.boundary("body").percepts.data[-1]
    assert math.hypot(end.x - 60, end.y - 40) < 3.0


def test_wall_added_in_front_is_felt_by_the_whisker():
    """A wall put across the robot's path mid-run turns its whisker on at the next ticks."""
    world = World([], {"far": Point(0, 100)}, Pose(0, 0, 90))
    runner = Runner(delivery_robot(world, ["far"]))
    runner.run(10)
    whiskers = runner.boundary("body").percepts
    assert not any(p.whisker for p in whiskers.data)
    y = runner.body.sense().y
    world.add_wall((-10, y + 4), (10, y + 4))
    runner.run(3)
    assert all(p.whisker for p in whiskers.data[-3:])


def test_removed_wall_is_no_longer_felt():
    """Removing a wall between ticks frees the whisker."""
    world = World([], {"far": Point(0, 100)}, Pose(0, 0, 90))
    wall = world.add_wall((-10, 3), (10, 3))
    body = DeliveryBody(world)
    assert body.sense().whisker
    world.remove_wall(wall)
    assert not body.sense().whisker


def test_slow_top_layer_still_sees_every_arrival():
    """With the top layer at period 5 the robot still reports all four arrivals."""
    _top, runner = default_run(top_period=5)
    assert arrivals(runner) == list(PLAN)
    assert list(runner.boundary("middle").percepts)[:3] == [1, 6, 11]


def test_crash_is_an_uncontrolled_reaction_of_the_body():
    """Driving into a wall crashes the body; it stays crashed and stops moving."""
    world = World([Segment(Point(-5, 0.5), Point(5, 0.5))], {}, Pose(0, 0, 90))
    body = DeliveryBody(world)
    body.act(Steer.STRAIGHT)
    assert body.crashed
    before = body.sense()
    body.act(Steer.LEFT)
    assert body.sense() == before
    assert before.crashed and (before.x, before.y) == (0.0, 0.0)


def test_body_turns_then_moves():
    """LEFT turns +18 degrees and then moves one unit along the new heading."""
    body = DeliveryBody(World([], {}, Pose(0, 0, 90)))
    body.act(Steer.LEFT)
    p = body.sense()
    assert p.compass == 108.0
    assert math.isclose(p.x, math.cos(math.radians(108)))
    assert math.isclose(p.y, math.sin(math.radians(108)))
    for _ in range(20):
        body.act(Steer.RIGHT)
    assert 0.0 <= body.sense().compass < 360.0


def test_shipped_body_and_layers_pass_the_checkers():
    """Every body and layer situated ships passes the public checkers."""
    for name in ("default", "trap"):
        sc = load_scenario(name)
        check_body(lambda sc=sc: DeliveryBody(sc.world, sc.body), list(Steer), ticks=120)
        top = delivery_robot(sc.world, sc.plan)
        check_hierarchy(top)
    sc = load_scenario("default")
    body = DeliveryBody(sc.world)
    percepts = [
        BodyPercept(0.0, 0.0, 90.0, False, False),
        BodyPercept(99.0, 9.0, 0.0, True, False),
        BodyPercept(50.0, 10.0, 180.0, False, True),
    ]
    check_layer(MiddleLayer(body), percepts, [None, Point(100, 10), Point(50, 10)])
    check_layer(
        TopLayer(MiddleLayer(body), PLAN, sc.world.locations),
        [Progress(), Progress(arrived=True), Progress(gave_up=True), Progress(crashed=True)],
        [None],
    )


@settings(max_examples=25, deadline=None)
@given(wall_lists, location_maps, st.data())
def test_generated_worlds_run_deterministically(walls, locations, data):
    """Any world and plan gives the same traces twice, and every run ends by one of the stop rules."""
    plan = data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=4))

    def once() -> tuple[object, ...]:
        world = World(
            [Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls],
            {k: Point(*v) for k, v in locations.items()},
            Pose(0, 0, 90),
        )
        runner = Runner(delivery_robot(world, plan))
        res = runner.run(1500, plan_finished)
        return res, [b.percepts.data for b in runner.boundaries]

    first, second = once(), once()
    assert first == second
    res = first[0]
    assert res.ticks == 1500 or plan_finished(res.report)


def test_unknown_plan_location_is_rejected():
    """A plan naming a location the world lacks fails before running, in one line."""
    sc = load_scenario("default")
    with pytest.raises(KeyError, match="unknown location 'kitchen'"):
        delivery_robot(sc.world, ["kitchen"])


@pytest.mark.parametrize("periods", [{}, {"top_period": 5}, {"middle_period": 2, "top_period": 6}])
def test_recording_does_not_change_the_run(periods):
    """A runner that records nothing drives the robot exactly as one that records every boundary."""
    results = []
    for record in (True, False):
        sc = load_scenario("default")
        runner = Runner(delivery_robot(sc.world, sc.plan, **periods), record=record)
        res = runner.run(5000, plan_finished)
        results.append((res, runner.body.sense(), [layer.state for layer in runner.layers]))
    assert results[0] == results[1]
