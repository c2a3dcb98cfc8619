"""The noisy body: seeded, off by default, and each kind of imperfection does what it says."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Point, Pose, Runner, Segment, SituatedError, World, check_body
from situated.delivery import BodyPercept, DeliveryBody, Steer, TopLayer, plan_finished
from situated.delivery.middle import MiddleLayer
from situated.delivery.noise import Contact, NoiseConfig, NoisyBody
from situated.delivery.scenario import load_scenario

ALL_NOISE = NoiseConfig(
    slip=3.0, speed=0.1, position=1.0, compass=5.0, whisker_miss=0.1, whisker_ghost=0.05, seed=11
)
STEERING = [Steer.LEFT, Steer.STRAIGHT, Steer.STRAIGHT, Steer.RIGHT]


def _percepts(make_body, ticks=400):
    sc = load_scenario("default")
    body = make_body(sc.world)
    top = TopLayer(MiddleLayer(body), sc.plan, sc.world.locations)
    runner = Runner(top)
    runner.run(ticks, plan_finished)
    return runner.boundaries[0].percepts.data


def test_no_noise_is_the_exact_body():
    """With the default configuration the noisy body senses and moves exactly as the exact body."""
    exact = _percepts(DeliveryBody)
    assert _percepts(NoisyBody) == exact
    assert _percepts(lambda w: NoisyBody(w, noise=NoiseConfig(seed=5))) == exact


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_noise_is_reproducible_for_a_seed(seed):
    """Two bodies with the same seed give the same run; another seed gives another run."""
    noise = NoiseConfig(**{**_fields(ALL_NOISE), "seed": seed})
    first = _percepts(lambda w: NoisyBody(w, noise=noise), 150)
    assert _percepts(lambda w: NoisyBody(w, noise=noise), 150) == first
    other = NoiseConfig(**{**_fields(ALL_NOISE), "seed": seed + 1})
    assert _percepts(lambda w: NoisyBody(w, noise=other), 150) != first


def _fields(n: NoiseConfig) -> dict[str, object]:
    return {f: getattr(n, f) for f in n.__slots__}


@pytest.mark.parametrize("contact", list(Contact))
def test_noisy_bodies_pass_the_body_checker(contact):
    """A body with every kind of noise is deterministic for its seed, senses purely, and resets."""
    sc = load_scenario("default")
    noise = NoiseConfig(**{**_fields(ALL_NOISE), "contact": contact})
    check_body(lambda: NoisyBody(sc.world, noise=noise), STEERING, ticks=120)
    check_body(lambda: NoisyBody(sc.world), STEERING)


def _walled() -> World:
    """A wall three units ahead of a robot heading north."""
    return World([Segment(Point(-10, 3.5), Point(10, 3.5))], {}, Pose(0, 0, 90))


def test_a_crash_stops_the_body_for_good():
    """By default a move into a wall crashes the body, as the exact body does."""
    body = NoisyBody(_walled())
    for _ in range(5):
        body.act(Steer.STRAIGHT)
    assert body.sense().crashed
    assert body.sense().y == 3.0


def test_a_bump_stops_and_turns_the_body():
    """With the bump reaction the body stays where it was, turned by bump_turn, and can drive on."""
    body = NoisyBody(_walled(), noise=NoiseConfig(contact=Contact.BUMP, bump_turn=90))
    for _ in range(4):
        body.act(Steer.STRAIGHT)
    p = body.sense()
    assert (p.x, p.y, p.compass, p.crashed) == (pytest.approx(0.0), 3.0, 180.0, False)
    body.act(Steer.STRAIGHT)
    assert body.sense().x == pytest.approx(-1.0)


def test_whisker_errors():
    """A certain false positive makes the whisker always on in the open; a certain miss makes it never on."""
    open_world = World([], {}, Pose(0, 0, 90))
    ghost = NoisyBody(open_world, noise=NoiseConfig(whisker_ghost=1.0))
    walled = NoisyBody(_walled(), noise=NoiseConfig(whisker_miss=1.0))
    assert DeliveryBody(_walled()).sense().whisker
    for _ in range(3):
        assert ghost.sense().whisker
        assert not walled.sense().whisker
        ghost.act(Steer.STRAIGHT)
        walled.act(Steer.LEFT)


def test_actuator_and_sensor_noise_have_the_configured_size():
    """Slip spreads the heading after a turn and position noise spreads the reading, by about their sigmas."""
    headings, readings = [], []
    for seed in range(300):
        body = NoisyBody(World(), noise=NoiseConfig(slip=2.0, position=1.5, seed=seed))
        readings.append(body.sense().x - body.x)
        body.act(Steer.LEFT)
        headings.append(body.heading - 108.0)
    assert _sd(headings) == pytest.approx(2.0, rel=0.2)
    assert _sd(readings) == pytest.approx(1.5, rel=0.2)


def _sd(xs: list[float]) -> float:
    m = sum(xs) / len(xs)
    return (sum((x - m) ** 2 for x in xs) / len(xs)) ** 0.5


@pytest.mark.parametrize(
    ("field", "value"), [("slip", -1.0), ("position", float("nan")), ("whisker_miss", 1.5), ("seed", 1.5)]
)
def test_bad_noise_is_rejected(field, value):
    """A negative, non-finite or out-of-range number is a one-line error naming the field."""
    with pytest.raises(SituatedError, match=field):
        NoiseConfig(**{field: value})


def test_the_noisy_robot_still_delivers():
    """With mild noise and bumps the seed's robot still visits its plan in order."""
    sc = load_scenario("default")
    body = NoisyBody(sc.world, noise=NoiseConfig(slip=1.0, speed=0.05, contact=Contact.BUMP, seed=3))
    top = TopLayer(MiddleLayer(body), sc.plan, sc.world.locations)
    runner = Runner(top)
    runner.run(3000, plan_finished)
    arrived = [r.arrived for r in runner.boundaries[-1].percepts.data if r.arrived]
    assert arrived == list(sc.plan)
    assert isinstance(runner.body.sense(), BodyPercept)
