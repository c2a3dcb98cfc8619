"""The pipeline, dead-reckoning and world-model controllers."""

from __future__ import annotations

import math

import pytest

from situated import Point, Runner, check_layer
from situated.delivery import (
    BodyPercept,
    DeliveryBody,
    MiddleConfig,
    MiddleLayer,
    Progress,
    Steer,
    TopLayer,
    delivery_robot,
    plan_finished,
)
from situated.delivery.agents import (
    Agent,
    BeliefConfig,
    BeliefLayer,
    DeadReckoningLayer,
    agent_robot,
)
from situated.delivery.noise import Contact, NoiseConfig, NoisyBody
from situated.delivery.pipeline import LatentTopLayer, PipelineAgent
from situated.delivery.scenario import load_scenario

PERCEPTS = [
    BodyPercept(0.0, 0.0, 90.0, False, False),
    BodyPercept(0.3, 1.0, 108.0, True, False),
    BodyPercept(50.0, 9.0, 0.0, False, False),
    BodyPercept(99.0, 10.0, 350.0, False, False),
    BodyPercept(3.0, 4.0, 200.0, True, True),
]
GOALS = [None, Point(100.0, 10.0), Point(50.0, 10.0)]


def _reports(runner):
    return [(r.arrived, t) for t, r in runner.boundaries[-1].percepts.items() if r.arrived]


def test_every_shipped_layer_passes_the_layer_checker():
    """Each new layer is pure, deterministic and causal, and its step agrees with command and transition."""
    sc = load_scenario("default")
    body = DeliveryBody(sc.world)
    for layer in (
        DeadReckoningLayer(body, sc.world.start),
        BeliefLayer(body, sc.world.start),
        BeliefLayer(body, sc.world.start, belief=BeliefConfig(position_gain=0.3, compass_gain=0.5)),
    ):
        check_layer(layer, PERCEPTS, GOALS)
    check_layer(PipelineAgent(body, sc.plan, sc.world.locations, latency=2), PERCEPTS, [None])
    progress = [Progress(), Progress(arrived=True), Progress(gave_up=True), Progress(crashed=True)]
    check_layer(LatentTopLayer(MiddleLayer(body), sc.plan, sc.world.locations, latency=3), progress, [None])


def test_the_world_model_escapes_the_trap():
    """In the trap world the belief-state controller reaches the goal at (90, 25); the seed's does not."""
    sc = load_scenario("trap")
    middle = MiddleConfig(give_up_after=None)
    seed = Runner(delivery_robot(sc.world, sc.plan, middle=middle))
    seed.run(3000, plan_finished)
    assert _reports(seed) == []
    runner = Runner(agent_robot(Agent.BELIEF, sc.world, sc.plan, middle=middle))
    runner.run(3000, plan_finished)
    assert [name for name, _ in _reports(runner)] == ["goal"]
    end = runner.body.sense()
    assert not end.crashed
    assert math.hypot(end.x - 90, end.y - 25) < 3.0


def test_dead_reckoning_on_the_exact_body_is_the_seeds_robot():
    """With no noise, dead reckoning's commands and positions are the seed's, and its estimate is exact."""
    sc = load_scenario("default")
    seed = Runner(delivery_robot(sc.world, sc.plan))
    seed.run(5000, plan_finished)
    top = agent_robot(Agent.DEAD_RECKONING, sc.world, sc.plan)
    runner = Runner(top)
    body = runner.body
    for _ in range(seed.tick):
        runner.step()
        state = top.below.state
        assert (state.x, state.y, state.heading) == (body.x, body.y, body.heading)
    assert runner.boundaries[0].commands.data == seed.boundaries[0].commands.data
    assert runner.boundaries[0].percepts.data == seed.boundaries[0].percepts.data
    assert _reports(runner) == _reports(seed)


def test_dead_reckoning_never_reads_position_or_compass():
    """Dead reckoning's commands do not change when the position and compass readings are scrambled."""
    sc = load_scenario("default")
    layer = DeadReckoningLayer(DeliveryBody(sc.world), sc.world.start)
    state = layer.initial_state()
    for p in PERCEPTS:
        scrambled = p._replace(x=-p.x + 7, y=p.y * 3, compass=(p.compass + 123) % 360)
        assert layer.step(state, p, GOALS[1]) == layer.step(state, scrambled, GOALS[1])
        state = layer.transition(state, p, GOALS[1])


def test_dead_reckoning_drifts_on_a_noisy_body_and_the_world_model_does_not():
    """With slipping turns the integrated pose wanders off; the filtered estimate stays near the truth."""
    sc = load_scenario("default")
    noise = NoiseConfig(slip=3.0, speed=0.1, position=1.0, compass=3.0, contact=Contact.BUMP, seed=2)
    errors = {}
    for agent in (Agent.DEAD_RECKONING, Agent.BELIEF):
        top = agent_robot(
            agent, sc.world, sc.plan, noise=noise, belief=BeliefConfig(position_gain=0.2, compass_gain=0.2)
        )
        runner = Runner(top)
        runner.run(150)
        state, body = top.below.state, runner.body
        assert isinstance(body, NoisyBody)
        errors[agent] = math.hypot(state.x - body.x, state.y - body.y)
    assert errors[Agent.DEAD_RECKONING] > 5.0
    assert errors[Agent.BELIEF] < 2.0


def test_the_pipeline_with_latency_reacts_late_to_the_whisker():
    """A pipeline thinking for longer than its whisker's reach crashes into the default world's first wall."""
    sc = load_scenario("default")
    fast = Runner(PipelineAgent(DeliveryBody(sc.world), sc.plan, sc.world.locations))
    fast.run(5000, plan_finished)
    slow = Runner(PipelineAgent(DeliveryBody(sc.world), sc.plan, sc.world.locations, latency=4))
    slow.run(5000, plan_finished)
    assert not fast.body.sense().crashed
    assert slow.body.sense().crashed


def test_the_latent_top_layer_does_not_skip_locations():
    """A slow top layer waits for its goal to reach the middle layer, so it visits every location in order."""
    sc = load_scenario("default")
    top = LatentTopLayer(MiddleLayer(DeliveryBody(sc.world)), sc.plan, sc.world.locations, latency=8)
    runner = Runner(top)
    runner.run(5000, plan_finished)
    assert [name for name, _ in _reports(runner)] == list(sc.plan)


@pytest.mark.parametrize("agent", list(Agent))
def test_every_agent_delivers_in_the_default_world(agent):
    """Each of the three controllers visits the default plan in order on the exact body."""
    sc = load_scenario("default")
    runner = Runner(agent_robot(agent, sc.world, sc.plan))
    runner.run(5000, plan_finished)
    assert [name for name, _ in _reports(runner)] == list(sc.plan)
    assert runner.body.sense().crashed is False
    assert isinstance(runner.boundaries[0].commands.data[0], Steer)
    assert isinstance(runner.top, TopLayer)
