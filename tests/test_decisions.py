"""Each decision of the delivery robot has one Python home; every copy kept apart on purpose equals it.

The homes: :mod:`situated.delivery.steering` (the seed's d and ``goal_is``),
:func:`situated.delivery.body.turn_and_move`, and the middle layer's
:func:`~situated.delivery.middle.progress`. The copies: the batched engine's
numba kernel, the seed's rule programs, and the plain benchmark reference.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from situated import Point, Runner, Segment, World
from situated.batch import COMMANDS, Batch, RobotSpec
from situated.delivery import DeliveryBody, MiddleConfig, MiddleLayer, Steer, delivery_robot, plan_finished
from situated.delivery.agents import BeliefLayer, DeadReckoningLayer
from situated.delivery.body import BodyConfig, turn_and_move
from situated.delivery.middle import progress
from situated.delivery.pipeline import PipelineAgent
from situated.delivery.rules import MiddleRules
from situated.delivery.steering import heading_difference, steer
from situated.geometry import normalize_heading
from situated.world import Pose
from strategies import far_coord, headings, location_maps, wall_lists


def _reference() -> ModuleType:
    """``benchmarks/reference_plain.py``, which is a script beside the benchmarks, not a package module."""
    path = Path(__file__).parent.parent / "benchmarks" / "reference_plain.py"
    spec = importlib.util.spec_from_file_location("reference_plain", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: The seed's rule programs steer within 11 degrees, as the seed writes them.
SEED_WITHIN = 11.0


@st.composite
def situations(draw: st.DrawFn) -> tuple[World, Point, float]:
    """A drawn world, a pose in it (the world's start), a goal and a straight-ahead margin."""
    walls = [Segment(Point(a, b), Point(c, d)) for a, b, c, d in draw(wall_lists)]
    goal = Point(draw(far_coord), draw(far_coord))
    place = st.floats(-60.0, 120.0, allow_nan=False)
    pose = Pose(draw(place), draw(place), draw(st.floats(0.0, 360.0, exclude_max=True)))
    within = draw(st.sampled_from([0.0, 5.0, SEED_WITHIN, 45.0, 179.0]))
    return World(walls, {"g": goal}, pose), goal, within


@given(headings, headings)
def test_heading_difference_is_the_signed_shortest_turn(g, c):
    """The seed's (G - C + 540) mod 360 - 180 lies in [-180, 180) and turns C onto G."""
    d = heading_difference(g, c)
    assert -180.0 <= d < 180.0
    assert math.isclose(normalize_heading(c + d), normalize_heading(g), abs_tol=1e-6) or math.isclose(
        abs(normalize_heading(c + d) - normalize_heading(g)), 360.0, abs_tol=1e-6
    )


@settings(max_examples=150)
@given(situations())
def test_every_python_controller_steers_by_the_home(situation):
    """The middle layer, the pipeline and both belief-state controllers take the home's first command."""
    world, goal, within = situation
    body = DeliveryBody(world)
    p = body.sense()
    home = steer(p.whisker, p.x, p.y, p.compass, goal, within)
    cfg = MiddleConfig(straight_within=within)
    middle = MiddleLayer(body, cfg)
    assert middle.command(middle.initial_state(), p, goal) is home
    assert middle.step(middle.initial_state(), p, goal)[0] is home
    pipeline = PipelineAgent(body, ("g",), world.locations, cfg)
    assert pipeline.step(pipeline.initial_state(), p, None)[0] is home
    for layer in (
        DeadReckoningLayer(body, world.start, None, cfg),
        BeliefLayer(body, world.start, None, cfg),
    ):
        assert layer.step(layer.initial_state(), p, goal)[0] is home, layer.name


@settings(max_examples=150)
@given(situations())
def test_the_kernel_steers_by_the_home(situation):
    """The batched engine's first command from a drawn pose is the home's, unless it reports a tie."""
    world, goal, within = situation
    p = DeliveryBody(world).sense()
    batch = Batch(world, [RobotSpec(("g",), start=world.start, middle=MiddleConfig(straight_within=within))])
    batch.run(1, record_commands=True)
    assume(not batch.tie_tick[0])
    assert COMMANDS[int(batch.commands[0][0])] is steer(p.whisker, p.x, p.y, p.compass, goal, within)


@settings(max_examples=60)
@given(situations())
def test_the_rule_programs_steer_by_the_home(situation):
    """The seed's middle layer as rules, asked through its layer interface, takes the home's command."""
    world, goal, _ = situation
    body = DeliveryBody(world)
    p = body.sense()
    rules = MiddleRules(body)
    state = rules.initial_state()
    rules.perceive(state, p)
    assert rules.step(state, p, goal)[0] is steer(p.whisker, p.x, p.y, p.compass, goal, SEED_WITHIN)


@given(
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(0.0, 360.0, exclude_max=True),
    st.sampled_from(list(Steer)),
    st.sampled_from([1.0, 18.0, 90.0, 359.0]),
    st.sampled_from([0.0, 0.5, 1.0, 3.0]),
)
def test_the_body_moves_as_turn_and_move_says(x, y, heading, command, turn, speed):
    """With no wall in the way, the body's act lands where ``turn_and_move`` predicts, to the bit."""
    cfg = BodyConfig(speed=speed, turn=turn)
    body = DeliveryBody(World((), {}, Pose(x, y, heading)), cfg)
    body.act(command)
    assert (body.x, body.y, body.heading) == turn_and_move(x, y, heading, command, cfg)


@settings(max_examples=40)
@given(wall_lists, location_maps, st.data())
def test_the_plain_reference_drives_as_the_hierarchy(walls, locations, data):
    """The benchmark's fused loop ends at the tick the seed's hierarchy (never giving up) ends.

    The reference's world and plan are module constants, so its loop stays as it
    is benchmarked; a fresh copy of the module is given the drawn ones. Both start
    at the world's default start pose.
    """
    plan = tuple(data.draw(st.lists(st.sampled_from(sorted(locations)), min_size=1, max_size=4)))
    world = World([Segment(Point(a, b), Point(c, d)) for a, b, c, d in walls], dict(locations.items()))
    assert (world.start.x, world.start.y, world.start.heading) == (0.0, 0.0, 90.0)
    reference = _reference()
    reference.WALLS = tuple(((a, b), (c, d)) for a, b, c, d in walls)
    reference.LOCATIONS = dict(locations.items())
    reference.PLAN = plan
    runner = Runner(delivery_robot(world, plan, middle=MiddleConfig(give_up_after=None)))
    runner.run(800, plan_finished)
    # The hierarchy reports a crash at the tick after it; the reference stops at the crash.
    report = runner.report
    assert report is not None
    assert reference.run(800) == (runner.tick - 1 if report.crashed else runner.tick)


@given(
    st.one_of(st.none(), st.builds(Point, far_coord, far_coord)),
    st.integers(0, 400),
    st.floats(-60.0, 120.0, allow_nan=False),
    st.floats(-60.0, 120.0, allow_nan=False),
    st.booleans(),
)
def test_the_middle_layer_reports_the_homes_progress(goal, leg_ticks, x, y, crashed):
    """The middle layer's percept to the top layer is ``progress`` of its previous goal and the leg so far."""
    cfg = MiddleConfig()
    layer = MiddleLayer(DeliveryBody(World((), {})), cfg)
    state = type(layer.initial_state())(goal, leg_ticks)
    p = DeliveryBody(World((), {}, Pose(x, y, 0.0))).sense()._replace(crashed=crashed)
    expected = progress(goal, leg_ticks, x, y, crashed, cfg.arrive_within, cfg.give_up_after)
    assert layer.perceive(state, p) == expected
    if goal is not None:
        dx, dy = x - goal.x, y - goal.y
        assert expected.arrived == (math.sqrt(dx * dx + dy * dy) < cfg.arrive_within)
        assert expected.gave_up == (leg_ticks >= 200)
