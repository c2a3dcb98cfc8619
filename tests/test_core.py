"""The generic core: traces, controllers, causality, and the runner's tick semantics."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from situated import (
    CausalityError,
    FunctionController,
    Layer,
    Runner,
    StopReason,
    Trace,
    check_causality,
    check_hierarchy,
    check_layer,
    transduce,
)
from situated.checkers import CheckError, check_body, check_controller
from strategies import traces
from toys import Counter, EventCounter, Threshold

ints = st.integers(min_value=-5, max_value=5)

running_sum = FunctionController(0, lambda s, p: s + p, lambda s, p: s + p)


def test_trace_is_a_map_from_ticks():
    """A trace with period 5 holds values at ticks 1, 6, 11 and nowhere else."""
    t = Trace(["a", "b", "c"], period=5)
    assert list(t) == [1, 6, 11]
    assert t[6] == "b"
    assert dict(t.items()) == {1: "a", 6: "b", 11: "c"}
    with pytest.raises(KeyError):
        t[2]
    assert t.upto(7) == Trace(["a", "b"], period=5)


def test_transduce_runs_sigma_and_chi():
    """c[t] = χ(s[t], p[t]) and s[t+1] = σ(s[t], p[t]), from the initial state."""
    assert transduce(running_sum, Trace([1, 2, 3])).data == [1, 3, 6]


@given(traces(ints))
def test_controllers_are_causal(percepts):
    """Every controller built from σ and χ passes the causality check."""
    check_causality(running_sum, percepts, alternatives=[-5, 0, 5])
    check_controller(running_sum, percepts, alternatives=[0, 9])


def lookahead(percepts: Trace[int]) -> Trace[int]:
    """A deliberately non-causal transduction: each command is the next percept."""
    vals = percepts.data
    return Trace([vals[i + 1] if i + 1 < len(vals) else 0 for i in range(len(vals))])


@given(st.lists(ints, min_size=2, max_size=10).map(Trace))
def test_a_lookahead_transduction_is_caught(percepts):
    """A transduction that peeks at the next percept is reported as not causal."""
    with pytest.raises(CausalityError, match="not causal"):
        check_causality(lookahead, percepts, alternatives=[99])


def test_a_subtly_non_causal_transduction_is_caught_without_alternatives():
    """Peeking at the final percept is caught by the reversed-suffix variants alone."""

    def peek_last(p: Trace[int]) -> Trace[int]:
        return Trace([p.data[-1]] * len(p))

    with pytest.raises(CausalityError):
        check_causality(peek_last, Trace([1, 2, 3]))


def test_percepts_flow_up_then_commands_flow_down():
    """At each tick the upper layer sees the lower's report first, then commands go down."""
    top = EventCounter(Threshold(Counter()))
    runner = Runner(top)
    runner.run(30)
    threshold = runner.boundary("threshold")
    body = runner.boundary("counter")
    # The event is reported at the tick the total first reaches 10 ...
    first = next(t for t, e in threshold.percepts.items() if e)
    assert body.percepts[first] >= 10 > body.percepts[first - 1]
    # ... and the command sent down at that same tick already counts it.
    assert threshold.commands[first] == threshold.commands[first - 1] + 1


@pytest.mark.parametrize("period", [1, 5, 7])
def test_slow_layer_sees_every_event_and_its_command_holds(period):
    """A slower layer sees every event from below exactly once, and between its ticks its command holds."""
    top = EventCounter(Threshold(Counter()), period=period)
    runner = Runner(top)
    runner.run(200)
    # The total is t - 1 at tick t, so an event happens at ticks 11, 21, ..., 191.
    assert top.state == 19
    seen = runner.boundary("threshold").percepts
    assert list(seen) == list(range(1, 201, period))
    for event in range(11, 200, 10):
        first_look = next(t for t in seen if t >= event)
        assert seen[first_look]
    told = runner.boundary("threshold").commands
    assert list(told) == list(seen)


def test_held_command_reaches_the_body_between_ticks():
    """A middle layer with period 3 keeps sending its last command to the body."""

    class Doubler(Threshold):
        def command(self, state: int, percept: int, command: int | None) -> int:
            return percept + 1

    runner = Runner(Doubler(Counter(), period=3))
    runner.run(9)
    totals = runner.boundary("counter").percepts
    # Commands are chosen at ticks 1, 4, 7 and each applies for three ticks.
    assert list(totals) == [1, 4, 7]
    assert totals.data == [0, 3, 15]  # +1 three times, then +4 three times
    assert runner.body.sense() == 15 + 3 * 16


def test_periods_must_nest():
    """A layer whose period is not a multiple of the one below is rejected."""
    with pytest.raises(ValueError, match="not a multiple"):
        Runner(EventCounter(Threshold(Counter(), period=2), period=3))
    with pytest.raises(CheckError):
        check_hierarchy(EventCounter(Threshold(Counter(), period=2), period=3))
    check_hierarchy(EventCounter(Threshold(Counter(), period=2), period=6))


def test_bad_period_is_rejected():
    """A period must be a positive whole number."""
    for bad in (0, -1):
        with pytest.raises(ValueError, match="positive whole number"):
            Threshold(Counter(), period=bad)
    # The compiled layer's typed signature refuses other types with a TypeError; from source, ValueError.
    with pytest.raises((TypeError, ValueError), match=r"positive whole number|int object expected"):
        Threshold(Counter(), period=1.5)  # type: ignore[arg-type]


def test_runner_stops_on_condition_and_is_deterministic():
    """The runner stops after the tick the condition holds; two runs record identical traces."""
    results = []
    for _ in range(2):
        r = Runner(EventCounter(Threshold(Counter())))
        res = r.run(1000, until=lambda seen: seen >= 3)
        results.append(
            (
                res,
                [b.percepts.data for b in r.boundaries],
                [b.commands and b.commands.data for b in r.boundaries],
            )
        )
    assert results[0] == results[1]
    res = results[0][0]
    assert res.reason is StopReason.UNTIL
    assert res.report == 3


def test_runner_continues_across_calls():
    """Calling run twice continues the clock and the traces."""
    r = Runner(EventCounter(Threshold(Counter())))
    r.run(7)
    r.run(5)
    assert r.tick == 12
    assert len(r.boundary("counter").percepts) == 12


def test_repr_shows_the_nesting():
    """A stack's repr reads like Gymnasium's wrappers, and .body reaches the bottom."""
    top = EventCounter(Threshold(Counter()))
    assert repr(top) == "<events<threshold<counter>>>"
    assert isinstance(top.body, Counter)


def test_toy_layers_pass_the_checkers():
    """The framework's own checkers accept well-behaved bodies and layers."""
    check_body(Counter, [0, 1, 2])
    check_layer(Threshold(Counter()), [0, 5, 12, 25], [None, 1, 3])
    check_layer(EventCounter(Threshold(Counter())), [False, True], [None])


def test_checker_catches_a_state_mutating_layer():
    """A layer that mutates its state in place is rejected."""

    class Mutating(Threshold):
        def initial_state(self):  # type: ignore[override]
            return [0]

        def perceive(self, state, percept):  # type: ignore[override]
            state.append(percept)
            return False

        def transition(self, state, percept, command):  # type: ignore[override]
            return [*state, percept]

    with pytest.raises(CheckError, match="changed the state"):
        check_layer(Mutating(Counter()), [1, 2], [None])


def test_a_layer_that_declares_mutable_state_is_checked_by_behaviour():
    """check_layer reads the class's ``mutable_state``: declared True, a store kept in place passes."""

    class Store(Threshold):
        mutable_state = True

        def initial_state(self):  # type: ignore[override]
            return []

        def perceive(self, state, percept):  # type: ignore[override]
            return percept in state

        def step(self, state, percept, command):  # type: ignore[override]
            state.append(percept)
            return 1, state

        def command(self, state, percept, command):  # type: ignore[override]
            return 1

        def transition(self, state, percept, command):  # type: ignore[override]
            state.append(percept)
            return state

    assert Layer.mutable_state is False
    check_layer(Store(Counter()), [1, 2], [None])
    Store.mutable_state = False
    with pytest.raises(CheckError, match="changed the state"):
        check_layer(Store(Counter()), [1, 2], [None])


class _Offset(Threshold):
    """A Threshold whose initial total is set after ``super().__init__``, as Gymnasium's envs set theirs."""

    name = "offset"

    def __init__(self, below, start: int, *, name: str | None = None) -> None:
        Layer.__init__(self, below, name=name)
        self.start = start

    def initial_state(self) -> int:
        return self.start


def test_state_is_made_at_reset_not_by_the_constructor():
    """A layer may set what ``initial_state`` reads after ``super().__init__``; reset makes the state."""
    top = _Offset(Counter(), 25)
    runner = Runner(top)
    assert top.state == 25
    runner.run(3)
    assert top.state == 2  # the counter's total before this tick's command
    top.reset()
    assert top.state == 25


@pytest.mark.parametrize("name", [None, "custom"])
def test_a_subclass_name_is_the_same_everywhere(name):
    """A subclass's class-level name, or one set on the instance, reaches repr, runner and traces alike."""
    top = _Offset(Counter(), 0, name=name)
    expected = name or "offset"
    runner = Runner(top)
    assert repr(top) == f"<{expected}<counter>>"
    assert [b.upper for b in runner.boundaries] == [expected, "runner"]
    assert top.name == expected
