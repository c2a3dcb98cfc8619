"""Layer latency: a command takes effect a fixed number of ticks after the percept it answers."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from situated import Body, Layer, Runner, VirtualBody
from situated.delivery import delivery_robot, plan_finished
from situated.delivery.pipeline import hierarchy_robot, pipeline_robot
from situated.delivery.scenario import load_scenario

NOT_YET = -1


class Log(Body[int, int]):
    """A body that senses how many ticks it has lived and remembers every command it acted on."""

    name = "log"

    def __init__(self) -> None:
        self.acted: list[int] = []

    def sense(self) -> int:
        return len(self.acted)

    def act(self, command: int) -> None:
        self.acted.append(command)

    def reset(self) -> None:
        self.acted = []


class Stamp(Layer[int, int, int, int, "int | None"]):
    """Sends down the tick at which it decided (the body's age plus one), or passes the command from above."""

    name = "stamp"

    def __init__(self, below: VirtualBody[int, int], *, relay: bool = False, **kw: int) -> None:
        self.relay = relay
        super().__init__(below, **kw)

    def initial_state(self) -> int:
        return 0

    def initial_command(self) -> int:
        return NOT_YET

    def perceive(self, state: int, percept: int) -> int:
        return percept

    def command(self, state: int, percept: int, command: int | None) -> int:
        if self.relay:
            return NOT_YET if command is None else command
        return percept + 1

    def transition(self, state: int, percept: int, command: int | None) -> int:
        return state + 1


def expected(tick: int, latency: int, period: int) -> int:
    """The tick of the latest decision (made at 1, 1 + period, ...) that has taken effect by ``tick``."""
    due = tick - latency
    if due < 1:
        return NOT_YET
    return 1 + (due - 1) // period * period


@settings(max_examples=60, deadline=None)
@given(latency=st.integers(0, 7), period=st.integers(1, 4), ticks=st.integers(1, 40))
def test_a_command_takes_effect_latency_ticks_after_its_percept(latency, period, ticks):
    """At every tick the body acts on the command decided `latency` ticks earlier, the last one holding."""
    body = Log()
    runner = Runner(Stamp(body, period=period, latency=latency))
    runner.run(ticks)
    assert body.acted == [expected(t, latency, period) for t in range(1, ticks + 1)]


@settings(max_examples=30, deadline=None)
@given(latency=st.integers(1, 6), split=st.integers(0, 20))
def test_latency_survives_splitting_a_run(latency, split):
    """Commands still in flight at the end of one call to run take effect during the next."""
    whole, parts = Log(), Log()
    Runner(Stamp(whole, latency=latency)).run(20)
    runner = Runner(Stamp(parts, latency=latency))
    runner.run(split)
    runner.run(20 - split)
    assert parts.acted == whole.acted


def test_an_upper_layers_latency_reaches_the_body_through_a_fast_layer():
    """A slow top layer's decision passes through a layer with no latency and reaches the body late."""
    body = Log()
    top = Stamp(Stamp(body, relay=True), latency=3)
    # The top layer stamps the tick it decided at with the body's age + 1 at that tick.
    Runner(top).run(10)
    assert body.acted == [NOT_YET] * 3 + list(range(1, 8))


def test_reset_clears_commands_in_flight():
    """After a reset the runner starts again with nothing in flight."""
    body = Log()
    runner = Runner(Stamp(body, latency=4))
    runner.run(6)
    runner.reset()
    runner.run(6)
    assert body.acted == [NOT_YET] * 4 + [1, 2]


@pytest.mark.parametrize("bad", [-1, -7])
def test_negative_latency_is_rejected(bad):
    """A latency must not be negative, whether given to the layer or set later."""
    with pytest.raises(ValueError, match="latency"):
        Stamp(Log(), latency=bad)
    layer = Stamp(Log())
    layer.latency = bad
    with pytest.raises(ValueError, match="latency"):
        Runner(layer)


@pytest.mark.parametrize("bad", [1.5, "2"])
def test_latency_that_is_not_a_whole_number_is_rejected(bad):
    """A latency of another type is refused when given, and when set later.

    The compiled layer's typed signature refuses it with a ``TypeError``;
    run from source, the layer's own check raises ``ValueError``.
    """
    with pytest.raises((TypeError, ValueError), match=r"latency|int object expected"):
        Stamp(Log(), latency=bad)
    layer = Stamp(Log())

    def set_later_and_run() -> None:
        layer.latency = bad
        Runner(layer)

    with pytest.raises((TypeError, ValueError), match=r"latency|int object expected"):
        set_later_and_run()


def test_no_latency_changes_nothing():
    """With no latency the pipeline and the slow-top hierarchy drive exactly as the seed's robot does."""
    sc = load_scenario("default")
    runs = []
    for top in (
        delivery_robot(sc.world, sc.plan),
        pipeline_robot(sc.world, sc.plan),
        hierarchy_robot(sc.world, sc.plan),
    ):
        runner = Runner(top)
        runner.run(5000, plan_finished)
        runs.append((runner.tick, runner.boundaries[0].percepts.data, runner.boundaries[0].commands.data))
    assert runs[0] == runs[1] == runs[2]


def test_the_general_loop_honours_latency_in_a_delivery_robot():
    """The pipeline's body receives its commands in the same order, delayed, as the runner's queue says."""
    sc = load_scenario("default")
    late = pipeline_robot(sc.world, sc.plan, latency=3)
    runner = Runner(late)
    runner.run(40)
    told = runner.boundaries[0].commands.data
    # The first three ticks the robot keeps straight while its first decisions are on their way.
    assert [c.value for c in told[:3]] == ["straight"] * 3
    # Re-deciding on the recorded percepts gives the commands that took effect three ticks later.
    state = late.initial_state()
    decided = []
    for p in runner.boundaries[0].percepts.data:
        c, state = late.step(state, p, None)
        decided.append(c)
    assert told[3:] == decided[: len(told) - 3]
